// Mathematical constants used across granudrum.
#pragma once

#include <numbers>

namespace granudrum {
inline constexpr double pi = std::numbers::pi;
} // namespace granudrum
