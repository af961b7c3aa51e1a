#include "tests/testing/hostile.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <thread>

#include "tests/testing/test_util.h"
#include "util/content_hash.h"

namespace fringe {
namespace testing {

namespace fs = std::filesystem;

HostileRun RunHostile(const std::string& command_line, double timeout_s) {
  TempDir tmp;
  const std::string out = tmp.File("out.txt"), err = tmp.File("err.txt");
  const auto start = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    const int in = open("/dev/null", O_RDONLY);
    const int o = open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int e = open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (in < 0 || o < 0 || e < 0) _exit(127);
    dup2(in, 0);
    dup2(o, 1);
    dup2(e, 2);
    setpgid(0, 0);  // its own process group: the time limit kills the whole command
    execl("/bin/sh", "sh", "-c", command_line.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  HostileRun r;
  if (pid < 0) return r;
  int status = 0;
  rusage usage{};
  while (true) {
    const pid_t done = wait4(pid, &status, WNOHANG, &usage);
    if (done == pid) break;
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >
        timeout_s) {
      kill(-pid, SIGKILL);
      wait4(pid, &status, 0, &usage);
      r.timed_out = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  // The shell execs the last command of a simple line, so its rusage is fringe's; a child of the
  // shell is counted through RUSAGE_CHILDREN of the shell, which wait4 reports as well.
  r.peak_mb = usage.ru_maxrss / 1024.0;
  if (!r.timed_out && WIFEXITED(status)) {
    r.exit_code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    r.signal = WTERMSIG(status);
  }
  // sh reports a child killed by a signal as 128 + signal.
  if (r.exit_code > 128 && r.exit_code < 128 + 65) {
    r.signal = r.exit_code - 128;
    r.exit_code = -1;
  }
  r.out = Slurp(out);
  r.err = Slurp(err);
  return r;
}

std::string TreeDigest(const std::string& dir) {
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(dir, ec))) return "";
  std::vector<std::string> entries;
  if (!fs::is_directory(dir, ec)) {
    entries.push_back("file " + std::to_string(Fnv1a(Slurp(dir))));
  } else {
    for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::end(it);
         it.increment(ec)) {
      const fs::path rel = fs::relative(it->path(), dir, ec);
      const fs::file_status st = it->symlink_status(ec);
      std::string e = rel.string() + " " + std::to_string(static_cast<int>(st.type()));
      if (fs::is_regular_file(st)) {
        e += " " + std::to_string(fs::file_size(it->path(), ec)) + " " +
             std::to_string(Fnv1a(Slurp(it->path().string())));
      }
      entries.push_back(e);
    }
  }
  std::sort(entries.begin(), entries.end());
  std::string all;
  for (const std::string& e : entries) all += e + "\n";
  return std::to_string(Fnv1a(all)) + " (" + std::to_string(entries.size()) + " entries)";
}

HostileRun ExpectRefused(const std::string& fringe_binary, const HostileCase& c) {
  const std::string before = c.out_dir.empty() ? "" : TreeDigest(c.out_dir);
  const HostileRun r = RunHostile(fringe_binary + " " + c.args);
  EXPECT_EQ(r.exit_code, c.exit_code) << c.name << ": signal " << r.signal << ", stderr: " << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << c.name << ": " << r.err;
  for (const std::string& n : c.names) {
    EXPECT_NE(r.err.find(n), std::string::npos)
        << c.name << ": stderr lacks '" << n << "': " << r.err;
  }
  if (!c.out_dir.empty()) {
    EXPECT_EQ(TreeDigest(c.out_dir), before) << c.name << ": " << c.out_dir << " changed";
  }
  EXPECT_LT(r.peak_mb, 1024.0) << c.name;
  EXPECT_LT(r.seconds, 10.0) << c.name;
  EXPECT_FALSE(r.timed_out) << c.name;
  return r;
}

}  // namespace testing
}  // namespace fringe
