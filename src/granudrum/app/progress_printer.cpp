// The progress display of the granudrum program (progress_printer.hpp).
#include "granudrum/app/progress_printer.hpp"

#include <algorithm>
#include <cstdarg>
#include <fmt/format.h>
#include <unistd.h>

namespace granudrum {

namespace {

// printf into a string: the program's progress lines always used printf's %g, kept exactly.
__attribute__((format(printf, 1, 2))) std::string printf_string(const char* format, ...) {
  std::va_list args, again;
  va_start(args, format);
  va_copy(again, args);
  const int n = std::vsnprintf(nullptr, 0, format, args);
  va_end(args);
  std::string s(static_cast<std::size_t>(std::max(n, 0)) + 1, '\0');
  std::vsnprintf(s.data(), s.size(), format, again);
  va_end(again);
  s.pop_back(); // the terminating NUL
  return s;
}

} // namespace

std::string hms(double s) {
  if (!(s >= 0.0) || s > 1e8)
    return "--:--:--";
  const auto t = static_cast<long>(s);
  return fmt::format("{:02d}:{:02d}:{:02d}", t / 3600, (t / 60) % 60, t % 60);
}

std::string progress_text(const Progress& p, bool tty) {
  if (p.stage == "fill") {
    return printf_string(
        "%sfill: t = %.4g s simulated, %g particles inserted, kinetic energy %.3g J/particle%s",
        tty ? "\r\033[K" : "", p.done, p.total, p.eta_s, tty ? "" : "\n");
  }
  const bool final = p.done >= p.total;
  const double frac = p.total > 0 ? std::min(1.0, p.done / p.total) : 0.0;
  if (tty) {
    const int width = 30, filled = static_cast<int>(frac * width);
    return printf_string("\r\033[K[%s%s] %6.2f/%g rotations  %.3g rot/h  ETA %s%s",
                         std::string(filled, '#').c_str(), std::string(width - filled, ' ').c_str(),
                         p.done, p.total, p.rate_per_hour, hms(p.eta_s).c_str(), final ? "\n" : "");
  }
  return printf_string("run: %.3f/%g rotations (%.1f%%), %.3g rotations/hour, ETA %s\n", p.done,
                       p.total, 100.0 * frac, p.rate_per_hour, hms(p.eta_s).c_str());
}

ProgressPrinter::ProgressPrinter(bool quiet, bool tty, std::FILE* out, Clock now)
    : quiet_(quiet), tty_(tty), out_(out), now_(std::move(now)) {}

ProgressPrinter ProgressPrinter::on_stderr(bool quiet) {
  return ProgressPrinter(quiet, isatty(STDERR_FILENO) != 0, stderr);
}

void ProgressPrinter::operator()(const Progress& p) {
  if (quiet_)
    return;
  const auto now = now_();
  // The run's final report is always printed; a fill has none.
  const bool final = p.stage != "fill" && p.done >= p.total;
  if (!tty_ && !final && now - last_ < std::chrono::seconds(10))
    return;
  last_ = now;
  std::fputs(progress_text(p, tty_).c_str(), out_);
}

void ProgressPrinter::end_line() {
  if (tty_ && !quiet_)
    std::fputc('\n', out_);
}

} // namespace granudrum
