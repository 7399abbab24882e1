// BinaryWriter / BinaryReader: the little-endian byte streams of checkpoints, bed caches and MPI
// messages. The reader checks every length against the bytes left, so truncated or hostile input
// gives an Error, never a crash or an absurd allocation.
#pragma once

#include "granudrum/core/error.hpp"

#include <bit>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace granudrum {

// The streams copy values (doubles, integers, and structs of them such as Vec3) as the host
// stores them, which is little-endian on every architecture granudrum is built for (amd64, arm64,
// ppc64el, riscv64). A big-endian host would write files that say little-endian and are not, and
// read every checkpoint of the others wrongly: it is refused here, at compile time, rather than
// byte-swapping each field of each struct on the hot path of MPI messages (docs/ARCHITECTURE.md).
static_assert(std::endian::native == std::endian::little,
              "granudrum's checkpoints, bed caches and messages are little-endian and are written "
              "as the host stores its values: build on a little-endian host (amd64, arm64, "
              "ppc64el, riscv64)");

class BinaryWriter {
public:
  template <class T>
  requires std::is_trivially_copyable_v<T>
  void put(const T& value) {
    const auto* p = reinterpret_cast<const char*>(&value);
    bytes_.append(p, sizeof(T));
  }
  template <class T>
  requires std::is_trivially_copyable_v<T>
  void put_span(std::span<const T> values) {
    put<std::uint64_t>(values.size());
    bytes_.append(reinterpret_cast<const char*>(values.data()), values.size_bytes());
  }
  template <class T>
  void put_vector(const std::vector<T>& values) {
    put_span(std::span<const T>(values));
  }
  void put_string(std::string_view s) {
    put<std::uint64_t>(s.size());
    bytes_.append(s.data(), s.size());
  }
  const std::string& bytes() const { return bytes_; }
  std::string take() { return std::move(bytes_); }
  /// Empties the stream and keeps its capacity (buffers reused step after step).
  void clear() { bytes_.clear(); }

private:
  std::string bytes_;
};

class BinaryReader {
public:
  BinaryReader(std::string_view bytes, std::string_view what) : bytes_(bytes), what_(what) {}

  template <class T>
  requires std::is_trivially_copyable_v<T> T get() {
    need(sizeof(T));
    T value;
    std::memcpy(&value, bytes_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return value;
  }
  template <class T>
  requires std::is_trivially_copyable_v<T> std::vector<T> get_vector() {
    const auto n = get<std::uint64_t>();
    if (n > (bytes_.size() - pos_) / sizeof(T))
      fail("a length runs past the end of the data");
    std::vector<T> v(static_cast<std::size_t>(n));
    if (n > 0) // memcpy from or to a null pointer is undefined even for zero bytes
      std::memcpy(v.data(), bytes_.data() + pos_, static_cast<std::size_t>(n) * sizeof(T));
    pos_ += static_cast<std::size_t>(n) * sizeof(T);
    return v;
  }
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    if (n > bytes_.size() - pos_)
      fail("a string runs past the end of the data");
    std::string s(bytes_.substr(pos_, static_cast<std::size_t>(n)));
    pos_ += static_cast<std::size_t>(n);
    return s;
  }
  bool at_end() const { return pos_ == bytes_.size(); }
  /// Bytes not read yet.
  std::size_t remaining() const { return bytes_.size() - pos_; }
  [[noreturn]] void fail(std::string_view why) const {
    throw Error(std::string(what_) + ": " + std::string(why) + " (offset " + std::to_string(pos_) +
                ")");
  }

private:
  void need(std::size_t n) const {
    if (bytes_.size() - pos_ < n)
      fail("unexpected end of data");
  }
  std::string_view bytes_;
  std::string_view what_;
  std::size_t pos_ = 0;
};

} // namespace granudrum
