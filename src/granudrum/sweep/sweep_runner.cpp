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

} // namespace

SweepOutcome run_sweep(const SweepOptions& options) {
  const auto log = [&](const std::string& s) {
    if (options.log)
      options.log(s);
  };
  const SweepSpec spec = load_sweep(options.sweep_file, options.base_overrides);
  const ExpandedSweep sweep = expand(spec);
  const nlohmann::json current = manifest(sweep);
  const SweepLayout layout{options.outdir};
  const fs::path dir = options.outdir;
  if (options.jobs < 1)
    throw Error("-j must be at least 1");
  const std::vector<std::size_t> mine = part_runs(sweep, options.part_k, options.part_n);

  // The folder: new, or a rerun of the same sweep.
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) {
    throw Error(fmt::format("the sweep folder '{}' is a file, not a folder; choose another -o",
                            dir.string()));
  }
  if (fs::exists(layout.manifest())) {
    const std::string diff = manifest_difference(read_json(layout.manifest()), current);
    if (!diff.empty() && !options.force) {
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
    if (!empty && !options.force) {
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

  // The plan: what each run of this part needs.
  SweepOutcome outcome;
  outcome.runs = mine.size();
  std::vector<Task> pending;
  std::map<std::string, BedState> beds;
  for (std::size_t index : mine) {
    const RunSpec& run = sweep.runs[index];
    Config expected = run_config(sweep, run);
    expected.run.threads = threads;
    const RunStatus status = run_status(layout, run.id);
    const fs::path run_dir = layout.run_dir(run.id);
    // The run's own resolved configuration, or (a run that failed before writing it) the one
    // the sweep gave it.
    bool matches = false;
    const fs::path saved =
        fs::exists(run_dir / "config.toml") ? run_dir / "config.toml" : layout.run_config(run.id);
    if (fs::exists(saved)) {
      try {
        matches = same_run_config(load_config(saved, {}), expected);
      } catch (const Error&) {
        matches = false;
      }
    }
    if (status.state == RunState::done && matches) {
      ++outcome.already_done;
      ++outcome.done;
      continue;
    }
    if (status.state == RunState::failed && matches && !options.retry_failed) {
      ++outcome.failed;
      outcome.problems.push_back(fmt::format("run {} failed before (rerun with --retry-failed): {}",
                                             run.id, status.message));
      continue;
    }
    if (fs::exists(run_dir) && !matches) {
      if (status.state != RunState::not_started) {
        log(fmt::format("run {}: its folder holds another configuration; it starts again", run.id));
      }
    }
    const bool resumable =
        matches && fs::exists(run_dir / "checkpoint.bin") && fs::exists(run_dir / "bed.txt");
    pending.push_back({index, resumable ? Mode::resume : Mode::fresh});
    write_file_atomic(layout.run_config(run.id), to_toml(expected));
    if (!resumable && !beds.contains(run.bed_id)) {
      beds[run.bed_id] = fs::exists(layout.bed(run.bed_id)) ? BedState::ready : BedState::missing;
    }
  }
  log(fmt::format("sweep {}: {} points x {} beds = {} runs{}; {} to do here ({} done before), -j "
                  "{}, {} thread{} per run",
                  options.sweep_file.string(), sweep.points.size(), spec.beds, sweep.runs.size(),
                  options.part_n > 1 ? fmt::format(", part {}/{} has {}", options.part_k,
                                                   options.part_n, mine.size())
                                     : "",
                  pending.size(), outcome.already_done, options.jobs,
                  threads == 0 ? std::string("all") : std::to_string(threads),
                  threads == 1 ? "" : "s"));

  std::map<std::string, std::string> bed_errors;
  std::vector<Child> running;
  bool stop_sent = false;
  std::size_t started = 0;
  const std::size_t total = pending.size();
  const auto write_status = [&](const RunSpec& run, const nlohmann::json& j) {
    write_json_atomic(layout.run_status(run.id), j);
  };

  const auto start_run = [&](const Task& task) {
    const RunSpec& run = sweep.runs[task.run];
    const fs::path run_dir = layout.run_dir(run.id);
    std::vector<std::string> args;
    if (task.mode == Mode::resume) {
      args = {"run", "--resume", run_dir.string()};
    } else {
      args = {"run",    layout.run_config(run.id).string(),
              "--bed",  layout.bed(run.bed_id).string(),
              "-o",     run_dir.string(),
              "--force"};
    }
    const auto now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
    const std::string header =
        fmt::format("=== granudrum sweep: {} run {} on {} at unix time {} ===\n",
                    task.mode == Mode::resume ? "resuming" : "starting", run.id, host_name(), now);
    const pid_t pid = spawn(options.executable, args, layout.run_log(run.id), header);
    write_status(run, {{"status", "running"}, {"pid", pid}, {"host", host_name()}});
    running.push_back({pid, false, task.run, "", {}, std::chrono::steady_clock::now()});
    ++started;
    log(fmt::format("[{}/{}] {} {}", started, total, task.mode == Mode::resume ? "resume" : "start",
                    run.id));
  };
  const auto start_fill = [&](const RunSpec& run) {
    Config fill = bed_config(sweep, run);
    fill.run.threads = threads;
    write_file_atomic(layout.bed_config(run.bed_id), to_toml(fill));
    const fs::path tmp =
        dir / "beds" / fmt::format(".{}.txt.tmp-{}-{}", run.bed_id, host_name(), ::getpid());
    const std::string header =
        fmt::format("=== granudrum sweep: filling bed {} on {} ===\n", run.bed_id, host_name());
    const pid_t pid =
        spawn(options.executable,
              {"fill", layout.bed_config(run.bed_id).string(), "-o", tmp.string(), "--force"},
              layout.bed_log(run.bed_id), header);
    beds[run.bed_id] = BedState::filling;
    running.push_back({pid, true, 0, run.bed_id, tmp, std::chrono::steady_clock::now()});
    log(fmt::format("fill {} (for {} and the runs that share it)", run.bed_id, run.id));
  };
  const auto fail_run = [&](const RunSpec& run, const std::string& message) {
    write_status(run, {{"status", "failed"}, {"message", message}});
    ++outcome.failed;
    outcome.problems.push_back(fmt::format("run {} failed: {}", run.id, message));
    log(fmt::format("run {} FAILED: {}", run.id, message));
  };
  const auto stopping = [&] {
    return options.stop_requested != nullptr && options.stop_requested->load();
  };

  while (!pending.empty() || !running.empty()) {
    // Start what can start: runs whose bed is ready first, then the fills they wait for.
    while (!stopping() && running.size() < options.jobs) {
      // Runs whose bed could not be filled fail with the fill's message.
      for (auto it = pending.begin(); it != pending.end();) {
        const RunSpec& run = sweep.runs[it->run];
        if (it->mode == Mode::fresh && beds[run.bed_id] == BedState::failed) {
          fail_run(run, bed_errors[run.bed_id]);
          it = pending.erase(it);
        } else {
          ++it;
        }
      }
      auto ready = pending.end();
      auto needs_fill = pending.end();
      for (auto it = pending.begin(); it != pending.end(); ++it) {
        const RunSpec& run = sweep.runs[it->run];
        const BedState bed = it->mode == Mode::resume ? BedState::ready : beds[run.bed_id];
        if (bed == BedState::ready) {
          ready = it;
          break;
        }
        if (bed == BedState::missing && needs_fill == pending.end())
          needs_fill = it;
      }
      if (ready != pending.end()) {
        const Task task = *ready;
        pending.erase(ready);
        start_run(task);
      } else if (needs_fill != pending.end()) {
        start_fill(sweep.runs[needs_fill->run]);
      } else {
        break;
      }
    }
    if (stopping() && !stop_sent) {
      stop_sent = true;
      log("stop requested: the running runs stop at their next sample with a checkpoint");
      for (const Child& c : running)
        ::kill(c.pid, c.is_fill ? SIGKILL : SIGTERM);
    }
    if (running.empty()) {
      if (stopping())
        break;
      if (!pending.empty()) {
        // Only runs waiting for failed beds are left; the loop above fails them.
        bool blocked = true;
        for (const Task& t : pending) {
          if (t.mode == Mode::resume || beds[sweep.runs[t.run].bed_id] != BedState::failed)
            blocked = false;
        }
        if (!blocked)
          throw Error("internal error: the sweep scheduler is stuck");
      }
      continue;
    }
    int wstatus = 0;
    const pid_t pid = ::waitpid(-1, &wstatus, WNOHANG);
    if (pid == 0 || (pid < 0 && errno == EINTR)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      continue;
    }
    if (pid < 0)
      throw Error(fmt::format("waiting for the sweep's runs failed: {}", std::strerror(errno)));
    const auto it =
        std::find_if(running.begin(), running.end(), [&](const Child& c) { return c.pid == pid; });
    if (it == running.end())
      continue;
    const Child child = *it;
    running.erase(it);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - child.started).count();
    const bool exited = WIFEXITED(wstatus);
    const int code = exited ? WEXITSTATUS(wstatus) : -1;
    if (child.is_fill) {
      if (exited && code == 0) {
        fs::rename(child.bed_tmp, layout.bed(child.bed_id), ec);
        if (ec) {
          beds[child.bed_id] = BedState::failed;
          bed_errors[child.bed_id] = fmt::format("cannot store the bed '{}': {}",
                                                 layout.bed(child.bed_id).string(), ec.message());
        } else {
          beds[child.bed_id] = BedState::ready;
          log(fmt::format("bed {} filled in {:.1f} s", child.bed_id, seconds));
        }
      } else {
        fs::remove(child.bed_tmp, ec);
        if (stopping() || !exited) {
          beds[child.bed_id] = BedState::missing;
          if (!stopping()) {
            // A killed fill (out of memory, an operator): its runs wait for the next rerun.
            const std::string why = signal_text(WTERMSIG(wstatus));
            log(fmt::format("fill {} was {}; its runs are left for a rerun", child.bed_id, why));
            for (auto p = pending.begin(); p != pending.end();) {
              const RunSpec& run = sweep.runs[p->run];
              if (p->mode == Mode::fresh && run.bed_id == child.bed_id) {
                ++outcome.unfinished;
                outcome.problems.push_back(
                    fmt::format("run {}: its bed's fill was {}", run.id, why));
                p = pending.erase(p);
              } else {
                ++p;
              }
            }
          }
        } else {
          beds[child.bed_id] = BedState::failed;
          bed_errors[child.bed_id] = fmt::format(
              "filling its bed {} failed (see {}): {}", child.bed_id,
              layout.bed_log(child.bed_id).string(), error_from_log(layout.bed_log(child.bed_id)));
          log(fmt::format("fill {} FAILED: {}", child.bed_id, bed_errors[child.bed_id]));
        }
      }
      continue;
    }
    const RunSpec& run = sweep.runs[child.run];
    if (exited && code == 0 && run_status(layout, run.id).state == RunState::done) {
      fs::remove(layout.run_status(run.id), ec);
      ++outcome.done;
      log(fmt::format("run {} done in {:.1f} s", run.id, seconds));
    } else if (exited && code == 3) {
      write_status(run, {{"status", "unfinished"}, {"message", "stopped on request"}});
      ++outcome.unfinished;
      log(fmt::format("run {} stopped with a checkpoint", run.id));
    } else if (!exited) {
      const std::string why = signal_text(WTERMSIG(wstatus));
      write_status(run, {{"status", "unfinished"}, {"message", why}});
      ++outcome.unfinished;
      outcome.problems.push_back(fmt::format("run {} was {}; a rerun resumes it", run.id, why));
      log(fmt::format("run {} was {}; a rerun of the sweep resumes it", run.id, why));
    } else {
      const std::string message = code == 0 ? "the run ended without a complete summary.json"
                                            : fmt::format("exit status {} (see {}): {}", code,
                                                          layout.run_log(run.id).string(),
                                                          error_from_log(layout.run_log(run.id)));
      fail_run(run, message);
    }
  }
  outcome.stopped = stopping();
  if (outcome.stopped) {
    outcome.unfinished += pending.size();
  }
  if (options.part_n == 1) {
    CollectOptions c;
    c.dir = dir;
    c.tools_dir = options.tools_dir;
    c.plots = options.plots;
    c.log = options.log;
    (void)collect(c);
  } else {
    log(fmt::format(
        "part {}/{}: {} of its {} runs done; when every part is done: granudrum sweep --collect {}",
        options.part_k, options.part_n, outcome.done, outcome.runs, dir.string()));
  }
  return outcome;
}

} // namespace granudrum::sweep
