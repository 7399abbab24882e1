// The sweep runner: checks the folder against the sweep's manifest, plans each run (skip,
// resume, start), fills the beds it needs and runs fills and runs as isolated child processes.
#include "granudrum/sweep/sweep_runner.hpp"

#include "granudrum/core/error.hpp"
#include "granudrum/io/config.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/sweep/sweep_results.hpp"
#include "granudrum/sweep/sweep_spec.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <map>
#include <sstream>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace granudrum::sweep {

namespace {

namespace fs = std::filesystem;

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0)
    return "unknown";
  return buf;
}

// The error a child printed: its last "granudrum: ... error" line, else its last line.
std::string error_from_log(const fs::path& log) {
  std::istringstream in(read_text(log));
  std::string line, last, error;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos)
      continue;
    last = line;
    if (line.starts_with("granudrum: error:") || line.starts_with("granudrum: internal error:"))
      error = line;
  }
  return error.empty() ? last : error;
}

// An exclusive lock on DIR/.lock-part-K-of-N, so that the same part never runs twice at once.
class FolderLock {
public:
  FolderLock(const fs::path& path, std::string_view what) {
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0)
      throw Error(
          fmt::format("cannot open the lock file '{}': {}", path.string(), std::strerror(errno)));
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd_);
      throw Error(fmt::format("another granudrum sweep is running {} in this folder (lock '{}')",
                              what, path.string()));
    }
  }
  ~FolderLock() {
    if (fd_ >= 0)
      ::close(fd_);
  }
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;

private:
  int fd_ = -1;
};

// Starts `executable args...` with stdout and stderr appended to `log`; the child dies with the
// sweep (PR_SET_PDEATHSIG), so a killed sweep leaves no run behind.
pid_t spawn(const fs::path& executable, const std::vector<std::string>& args, const fs::path& log,
            const std::string& header) {
  std::vector<std::string> words = {executable.string()};
  words.insert(words.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& w : words)
    argv.push_back(w.data());
  argv.push_back(nullptr);
  const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0)
    throw Error(fmt::format("cannot write the log '{}': {}", log.string(), std::strerror(errno)));
  if (::write(fd, header.data(), header.size()) < 0) {
    ::close(fd);
    throw Error(fmt::format("cannot write the log '{}': {}", log.string(), std::strerror(errno)));
  }
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fd);
    throw Error(fmt::format("cannot start a child process: {}", std::strerror(errno)));
  }
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent)
      ::_exit(127);
    const int null_in = ::open("/dev/null", O_RDONLY);
    if (null_in >= 0)
      ::dup2(null_in, STDIN_FILENO);
    ::dup2(fd, STDOUT_FILENO);
    ::dup2(fd, STDERR_FILENO);
    ::execv(argv[0], argv.data());
    const char msg[] = "granudrum: error: cannot execute the granudrum binary\n";
    (void)!::write(STDERR_FILENO, msg, sizeof msg - 1);
    ::_exit(127);
  }
  ::close(fd);
  return pid;
}

std::string signal_text(int sig) {
  const char* name = ::strsignal(sig);
  return fmt::format("killed by signal {} ({})", sig, name ? name : "?");
}

bool same_run_config(Config a, Config b) {
  a.run.threads = 0;
  b.run.threads = 0;
  return a == b;
}

enum class Mode { fresh, resume };

struct Task {
  std::size_t run = 0;
  Mode mode = Mode::fresh;
};

struct Child {
  pid_t pid = 0;
  bool is_fill = false;
  std::size_t run = 0; // for a run
  std::string bed_id;  // for a fill
  fs::path bed_tmp;    // for a fill
  std::chrono::steady_clock::time_point started;
};

enum class BedState { missing, filling, ready, failed };

// The folder: new, or a rerun of the same sweep (or another one, or other files, with --force).
void check_folder(const fs::path& dir, const SweepLayout& layout, const nlohmann::json& current,
                  bool force) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) {
    throw Error(fmt::format("the sweep folder '{}' is a file, not a folder; choose another -o",
                            dir.string()));
  }
  if (fs::exists(layout.manifest())) {
    const std::string diff = manifest_difference(read_json(layout.manifest()), current);
    if (!diff.empty() && !force) {
      throw Error(fmt::format(
          "'{}' holds another sweep: {}. Use another -o, or --force to run this sweep there "
          "(runs whose configuration changed start again)",
          dir.string(), diff));
    }
  } else if (fs::exists(dir)) {
    bool empty = true;
    for (const auto& e : fs::directory_iterator(dir)) {
      // Hidden files and a prepared bed cache (beds/, e.g. copied from another sweep) are fine.
      const std::string name = e.path().filename().string();
      if (!name.starts_with(".") && !(name == "beds" && e.is_directory()))
        empty = false;
    }
    if (!empty && !force) {
      throw Error(fmt::format(
          "'{}' exists and is not a sweep folder (it has no sweep.json); choose another -o, or "
          "pass --force to use it",
          dir.string()));
    }
  }
  for (const char* sub : {"runs", "configs", "logs", "status", "beds"}) {
    fs::create_directories(dir / sub, ec);
    if (ec)
      throw Error(fmt::format("cannot create '{}': {}", (dir / sub).string(), ec.message()));
  }
}

// The runs of this part, the beds they need and the child processes that fill and run them:
// plan() decides what each run needs, run() starts fills and runs, up to -j at a time, until
// every one has ended (or a stop was asked for), and records how each ended in the outcome.
class Scheduler {
public:
  Scheduler(const SweepOptions& options, const ExpandedSweep& sweep, int threads)
      : options_(options), sweep_(sweep), layout_{options.outdir}, dir_(options.outdir),
        threads_(threads) {}

  void plan(const std::vector<std::size_t>& mine);
  void log_plan(std::size_t beds_per_point, std::size_t part_runs) const;
  void run();
  SweepOutcome& outcome() { return outcome_; }
  bool stopping() const {
    return options_.stop_requested != nullptr && options_.stop_requested->load();
  }
  std::size_t pending() const { return pending_.size(); }
  void log(const std::string& s) const {
    if (options_.log)
      options_.log(s);
  }

private:
  void write_status(const RunSpec& run, const nlohmann::json& j) const {
    write_json_atomic(layout_.run_status(run.id), j);
  }
  void start_what_can_start();
  void fail_runs_of_failed_beds();
  void start_run(const Task& task);
  void start_fill(const RunSpec& run);
  void fail_run(const RunSpec& run, const std::string& message);
  void check_not_stuck();
  void wait_for_one();
  void fill_ended(const Child& child, int wstatus, double seconds);
  void fill_killed(const Child& child, int wstatus);
  void run_ended(const Child& child, int wstatus, double seconds);

  const SweepOptions& options_;
  const ExpandedSweep& sweep_;
  const SweepLayout layout_;
  const fs::path dir_;
  const int threads_;
  SweepOutcome outcome_;
  std::vector<Task> pending_;
  std::map<std::string, BedState> beds_;
  std::map<std::string, std::string> bed_errors_;
  std::vector<Child> running_;
  bool stop_sent_ = false;
  std::size_t started_ = 0;
  std::size_t total_ = 0;
};

// What each run of this part needs: nothing (done, or failed before), a resume or a fresh start,
// and for a fresh start its bed.
void Scheduler::plan(const std::vector<std::size_t>& mine) {
  outcome_.runs = mine.size();
  for (std::size_t index : mine) {
    const RunSpec& run = sweep_.runs[index];
    Config expected = run_config(sweep_, run);
    expected.run.threads = threads_;
    const RunStatus status = run_status(layout_, run.id);
    const fs::path run_dir = layout_.run_dir(run.id);
    // The run's own resolved configuration, or (a run that failed before writing it) the one
    // the sweep gave it.
    bool matches = false;
    const fs::path saved =
        fs::exists(run_dir / "config.toml") ? run_dir / "config.toml" : layout_.run_config(run.id);
    if (fs::exists(saved)) {
      try {
        matches = same_run_config(load_config(saved, {}), expected);
      } catch (const Error&) {
        matches = false;
      }
    }
    if (status.state == RunState::done && matches) {
      ++outcome_.already_done;
      ++outcome_.done;
      continue;
    }
    if (status.state == RunState::failed && matches && !options_.retry_failed) {
      ++outcome_.failed;
      outcome_.problems.push_back(fmt::format(
          "run {} failed before (rerun with --retry-failed): {}", run.id, status.message));
      continue;
    }
    if (fs::exists(run_dir) && !matches) {
      if (status.state != RunState::not_started) {
        log(fmt::format("run {}: its folder holds another configuration; it starts again", run.id));
      }
    }
    const bool resumable =
        matches && fs::exists(run_dir / "checkpoint.bin") && fs::exists(run_dir / "bed.txt");
    pending_.push_back({index, resumable ? Mode::resume : Mode::fresh});
    write_file_atomic(layout_.run_config(run.id), to_toml(expected));
    if (!resumable && !beds_.contains(run.bed_id)) {
      beds_[run.bed_id] = fs::exists(layout_.bed(run.bed_id)) ? BedState::ready : BedState::missing;
    }
  }
  total_ = pending_.size();
}

void Scheduler::log_plan(std::size_t beds_per_point, std::size_t part_runs) const {
  log(fmt::format(
      "sweep {}: {} points x {} beds = {} runs{}; {} to do here ({} done before), -j "
      "{}, {} thread{} per run",
      options_.sweep_file.string(), sweep_.points.size(), beds_per_point, sweep_.runs.size(),
      options_.part_n > 1
          ? fmt::format(", part {}/{} has {}", options_.part_k, options_.part_n, part_runs)
          : "",
      pending_.size(), outcome_.already_done, options_.jobs,
      threads_ == 0 ? std::string("all") : std::to_string(threads_), threads_ == 1 ? "" : "s"));
}

void Scheduler::run() {
  while (!pending_.empty() || !running_.empty()) {
    start_what_can_start();
    if (stopping() && !stop_sent_) {
      stop_sent_ = true;
      log("stop requested: the running runs stop at their next sample with a checkpoint");
      for (const Child& c : running_)
        ::kill(c.pid, c.is_fill ? SIGKILL : SIGTERM);
    }
    if (running_.empty()) {
      if (stopping())
        break;
      check_not_stuck();
      continue;
    }
    wait_for_one();
  }
}

// Runs whose bed is ready first, then the fills they wait for.
void Scheduler::start_what_can_start() {
  while (!stopping() && running_.size() < options_.jobs) {
    fail_runs_of_failed_beds();
    auto ready = pending_.end();
    auto needs_fill = pending_.end();
    for (auto it = pending_.begin(); it != pending_.end(); ++it) {
      const RunSpec& run = sweep_.runs[it->run];
      const BedState bed = it->mode == Mode::resume ? BedState::ready : beds_[run.bed_id];
      if (bed == BedState::ready) {
        ready = it;
        break;
      }
      if (bed == BedState::missing && needs_fill == pending_.end())
        needs_fill = it;
    }
    if (ready != pending_.end()) {
      const Task task = *ready;
      pending_.erase(ready);
      start_run(task);
    } else if (needs_fill != pending_.end()) {
      start_fill(sweep_.runs[needs_fill->run]);
    } else {
      break;
    }
  }
}

// Runs whose bed could not be filled fail with the fill's message.
void Scheduler::fail_runs_of_failed_beds() {
  for (auto it = pending_.begin(); it != pending_.end();) {
    const RunSpec& run = sweep_.runs[it->run];
    if (it->mode == Mode::fresh && beds_[run.bed_id] == BedState::failed) {
      fail_run(run, bed_errors_[run.bed_id]);
      it = pending_.erase(it);
    } else {
      ++it;
    }
  }
}

void Scheduler::start_run(const Task& task) {
  const RunSpec& run = sweep_.runs[task.run];
  const fs::path run_dir = layout_.run_dir(run.id);
  std::vector<std::string> args;
  if (task.mode == Mode::resume) {
    args = {"run", "--resume", run_dir.string()};
  } else {
    args = {"run",    layout_.run_config(run.id).string(),
            "--bed",  layout_.bed(run.bed_id).string(),
            "-o",     run_dir.string(),
            "--force"};
  }
  const auto now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  const std::string header =
      fmt::format("=== granudrum sweep: {} run {} on {} at unix time {} ===\n",
                  task.mode == Mode::resume ? "resuming" : "starting", run.id, host_name(), now);
  const pid_t pid = spawn(options_.executable, args, layout_.run_log(run.id), header);
  write_status(run, {{"status", "running"}, {"pid", pid}, {"host", host_name()}});
  running_.push_back({pid, false, task.run, "", {}, std::chrono::steady_clock::now()});
  ++started_;
  log(fmt::format("[{}/{}] {} {}", started_, total_, task.mode == Mode::resume ? "resume" : "start",
                  run.id));
}

void Scheduler::start_fill(const RunSpec& run) {
  Config fill = bed_config(sweep_, run);
  fill.run.threads = threads_;
  write_file_atomic(layout_.bed_config(run.bed_id), to_toml(fill));
  const fs::path tmp =
      dir_ / "beds" / fmt::format(".{}.txt.tmp-{}-{}", run.bed_id, host_name(), ::getpid());
  const std::string header =
      fmt::format("=== granudrum sweep: filling bed {} on {} ===\n", run.bed_id, host_name());
  const pid_t pid =
      spawn(options_.executable,
            {"fill", layout_.bed_config(run.bed_id).string(), "-o", tmp.string(), "--force"},
            layout_.bed_log(run.bed_id), header);
  beds_[run.bed_id] = BedState::filling;
  running_.push_back({pid, true, 0, run.bed_id, tmp, std::chrono::steady_clock::now()});
  log(fmt::format("fill {} (for {} and the runs that share it)", run.bed_id, run.id));
}

void Scheduler::fail_run(const RunSpec& run, const std::string& message) {
  write_status(run, {{"status", "failed"}, {"message", message}});
  ++outcome_.failed;
  outcome_.problems.push_back(fmt::format("run {} failed: {}", run.id, message));
  log(fmt::format("run {} FAILED: {}", run.id, message));
}

// Nothing runs and runs are left: only runs waiting for failed beds may be, and the next
// start_what_can_start fails them.
void Scheduler::check_not_stuck() {
  if (pending_.empty())
    return;
  bool blocked = true;
  for (const Task& t : pending_) {
    if (t.mode == Mode::resume || beds_[sweep_.runs[t.run].bed_id] != BedState::failed)
      blocked = false;
  }
  if (!blocked)
    throw Error("internal error: the sweep scheduler is stuck");
}

// Waits (polling, so that a stop request is seen) for one child to end and records how it ended.
void Scheduler::wait_for_one() {
  int wstatus = 0;
  const pid_t pid = ::waitpid(-1, &wstatus, WNOHANG);
  if (pid == 0 || (pid < 0 && errno == EINTR)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    return;
  }
  if (pid < 0)
    throw Error(fmt::format("waiting for the sweep's runs failed: {}", std::strerror(errno)));
  const auto it =
      std::find_if(running_.begin(), running_.end(), [&](const Child& c) { return c.pid == pid; });
  if (it == running_.end())
    return;
  const Child child = *it;
  running_.erase(it);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - child.started).count();
  if (child.is_fill)
    fill_ended(child, wstatus, seconds);
  else
    run_ended(child, wstatus, seconds);
}

void Scheduler::fill_ended(const Child& child, int wstatus, double seconds) {
  const bool exited = WIFEXITED(wstatus);
  const int code = exited ? WEXITSTATUS(wstatus) : -1;
  std::error_code ec;
  if (exited && code == 0) {
    fs::rename(child.bed_tmp, layout_.bed(child.bed_id), ec);
    if (ec) {
      beds_[child.bed_id] = BedState::failed;
      bed_errors_[child.bed_id] = fmt::format("cannot store the bed '{}': {}",
                                              layout_.bed(child.bed_id).string(), ec.message());
    } else {
      beds_[child.bed_id] = BedState::ready;
      log(fmt::format("bed {} filled in {:.1f} s", child.bed_id, seconds));
    }
    return;
  }
  fs::remove(child.bed_tmp, ec);
  if (stopping() || !exited) {
    beds_[child.bed_id] = BedState::missing;
    if (!stopping())
      fill_killed(child, wstatus);
  } else {
    beds_[child.bed_id] = BedState::failed;
    bed_errors_[child.bed_id] = fmt::format("filling its bed {} failed (see {}): {}", child.bed_id,
                                            layout_.bed_log(child.bed_id).string(),
                                            error_from_log(layout_.bed_log(child.bed_id)));
    log(fmt::format("fill {} FAILED: {}", child.bed_id, bed_errors_[child.bed_id]));
  }
}

// A killed fill (out of memory, an operator): its runs wait for the next rerun.
void Scheduler::fill_killed(const Child& child, int wstatus) {
  const std::string why = signal_text(WTERMSIG(wstatus));
  log(fmt::format("fill {} was {}; its runs are left for a rerun", child.bed_id, why));
  for (auto p = pending_.begin(); p != pending_.end();) {
    const RunSpec& run = sweep_.runs[p->run];
    if (p->mode == Mode::fresh && run.bed_id == child.bed_id) {
      ++outcome_.unfinished;
      outcome_.problems.push_back(fmt::format("run {}: its bed's fill was {}", run.id, why));
      p = pending_.erase(p);
    } else {
      ++p;
    }
  }
}

void Scheduler::run_ended(const Child& child, int wstatus, double seconds) {
  const bool exited = WIFEXITED(wstatus);
  const int code = exited ? WEXITSTATUS(wstatus) : -1;
  const RunSpec& run = sweep_.runs[child.run];
  if (exited && code == 0 && run_status(layout_, run.id).state == RunState::done) {
    std::error_code ec;
    fs::remove(layout_.run_status(run.id), ec);
    ++outcome_.done;
    log(fmt::format("run {} done in {:.1f} s", run.id, seconds));
  } else if (exited && code == 3) {
    write_status(run, {{"status", "unfinished"}, {"message", "stopped on request"}});
    ++outcome_.unfinished;
    log(fmt::format("run {} stopped with a checkpoint", run.id));
  } else if (!exited) {
    const std::string why = signal_text(WTERMSIG(wstatus));
    write_status(run, {{"status", "unfinished"}, {"message", why}});
    ++outcome_.unfinished;
    outcome_.problems.push_back(fmt::format("run {} was {}; a rerun resumes it", run.id, why));
    log(fmt::format("run {} was {}; a rerun of the sweep resumes it", run.id, why));
  } else {
    const std::string message = code == 0 ? "the run ended without a complete summary.json"
                                          : fmt::format("exit status {} (see {}): {}", code,
                                                        layout_.run_log(run.id).string(),
                                                        error_from_log(layout_.run_log(run.id)));
    fail_run(run, message);
  }
}

} // namespace

SweepOutcome run_sweep(const SweepOptions& options) {
  const SweepSpec spec = load_sweep(options.sweep_file, options.base_overrides);
  const ExpandedSweep sweep = expand(spec);
  const nlohmann::json current = manifest(sweep);
  const SweepLayout layout{options.outdir};
  const fs::path dir = options.outdir;
  if (options.jobs < 1)
    throw Error("-j must be at least 1");
  const std::vector<std::size_t> mine = part_runs(sweep, options.part_k, options.part_n);

  check_folder(dir, layout, current, options.force);
  const FolderLock lock(dir / fmt::format(".lock-part-{}-of-{}", options.part_k, options.part_n),
                        fmt::format("part {}/{}", options.part_k, options.part_n));
  if (!fs::exists(layout.manifest()) || read_json(layout.manifest()) != current) {
    write_json_atomic(layout.manifest(), current);
  }
  write_file_atomic(dir / "sweep.toml", read_text(options.sweep_file));
  write_file_atomic(dir / "base.toml", spec.base_toml);

  const Config base = parse_config(spec.base_toml, "base");
  const int threads = options.threads_per_run ? *options.threads_per_run
                      : spec.threads_per_run  ? *spec.threads_per_run
                      : options.jobs > 1      ? 1
                                              : base.run.threads;

  Scheduler scheduler(options, sweep, threads);
  scheduler.plan(mine);
  scheduler.log_plan(spec.beds, mine.size());
  scheduler.run();

  SweepOutcome& outcome = scheduler.outcome();
  outcome.stopped = scheduler.stopping();
  if (outcome.stopped) {
    outcome.unfinished += scheduler.pending();
  }
  if (options.part_n == 1) {
    CollectOptions c;
    c.dir = dir;
    c.tools_dir = options.tools_dir;
    c.plots = options.plots;
    c.log = options.log;
    (void)collect(c);
  } else {
    scheduler.log(fmt::format(
        "part {}/{}: {} of its {} runs done; when every part is done: granudrum sweep --collect {}",
        options.part_k, options.part_n, outcome.done, outcome.runs, dir.string()));
  }
  return std::move(outcome);
}

} // namespace granudrum::sweep
