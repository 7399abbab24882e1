// fit_outdir: the kinetic fit of a run folder, written beside its time series (granudrum fit,
// and the end of every run).
#pragma once

#include "granudrum/analysis/kinetic_fit.hpp"

#include <filesystem>

namespace granudrum {

/// Fits the kinetic model to OUTDIR/timeseries.csv, writes the fit into OUTDIR/summary.json and
/// OUTDIR/fit.json, and returns it (granudrum fit).
KineticFit fit_outdir(const std::filesystem::path& outdir);

} // namespace granudrum
