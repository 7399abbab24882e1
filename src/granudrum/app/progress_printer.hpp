// The progress display of the granudrum program: a redrawn bar on a terminal, a plain line
// every 10 s otherwise, for the fill and the run (Progress of sim/drum_run.hpp).
#pragma once

#include "granudrum/sim/drum_run.hpp"

#include <chrono>
#include <cstdio>
#include <functional>
#include <string>

namespace granudrum {

/// "hh:mm:ss" of a number of seconds; "--:--:--" for a negative, NaN or absurd (> 1e8 s) one.
std::string hms(double s);

/// The text of one progress report, as printed: on a terminal (`tty`) it starts with "\r" and
/// the erase-line escape and, for the run, is the bar ("\n" after the final one); otherwise
/// one line ending in "\n".
std::string progress_text(const Progress& p, bool tty);

class ProgressPrinter {
public:
  using Clock = std::function<std::chrono::steady_clock::time_point()>;
  /// Writes to `out`; `tty` picks the redrawn bar; `now` is the clock of the 10 s spacing of
  /// plain lines (a test passes its own).
  ProgressPrinter(bool quiet, bool tty, std::FILE* out, Clock now = std::chrono::steady_clock::now);
  /// On stderr, with the bar when stderr is a terminal.
  static ProgressPrinter on_stderr(bool quiet);

  /// Prints `p` unless quiet; without a terminal only 10 s after the last line printed (and the
  /// run's final report always).
  void operator()(const Progress& p);
  /// Ends the bar's line (on a terminal only), so that what follows starts a line of its own.
  void end_line();

private:
  bool quiet_, tty_;
  std::FILE* out_;
  Clock now_;
  std::chrono::steady_clock::time_point last_{};
};

} // namespace granudrum
