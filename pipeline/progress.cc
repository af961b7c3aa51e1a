#include "pipeline/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>

namespace fringe {

ProgressReporter::ProgressReporter(std::string what, int total, int tty, std::FILE* out)
    : what_(std::move(what)),
      total_(std::max(total, 0)),
      tty_(tty < 0 ? isatty(fileno(out)) != 0 : tty != 0),
      out_(out),
      start_(std::chrono::steady_clock::now()),
      last_line_(start_),
      line_every_(std::max(1, total_ / 20)) {}

std::string ProgressReporter::FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = std::lround(seconds);
  char buf[32];
  if (s < 60) {
    std::snprintf(buf, sizeof buf, "%ld s", s);
  } else if (s < 3600) {
    std::snprintf(buf, sizeof buf, "%ld:%02ld", s / 60, s % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", s / 3600, (s / 60) % 60, s % 60);
  }
  return buf;
}

std::string ProgressReporter::Line(int done, int skipped, int failed, double elapsed_s) const {
  constexpr int kWidth = 30;
  const int filled = total_ > 0 ? kWidth * done / total_ : kWidth;
  std::string bar = "[" + std::string(filled, '#') + std::string(kWidth - filled, '-') + "] ";
  char buf[256];
  const int computed = done - skipped;
  const double rate = elapsed_s > 0 && computed > 0 ? computed / elapsed_s : 0.0;
  std::snprintf(buf, sizeof buf, "%d/%d %s", done, total_, what_.c_str());
  std::string s = bar + buf;
  if (rate > 0) {
    std::snprintf(buf, sizeof buf, ", %.2f %s/s, ETA %s", rate, what_.c_str(),
                  FormatDuration((total_ - done) / rate).c_str());
    s += buf;
  }
  if (skipped > 0) s += ", " + std::to_string(skipped) + " resumed";
  if (failed > 0) s += ", " + std::to_string(failed) + " failed";
  return s;
}

void ProgressReporter::Update(int done, int skipped, int failed) {
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  if (tty_) {
    std::fprintf(out_, "\r%s\033[K", Line(done, skipped, failed, elapsed).c_str());
    std::fflush(out_);
    return;
  }
  const bool due = done == total_ || done - last_done_ >= line_every_ ||
                   std::chrono::duration<double>(now - last_line_).count() >= 10.0;
  if (!due || done == last_done_) return;
  std::fprintf(out_, "progress %s\n", Line(done, skipped, failed, elapsed).c_str());
  std::fflush(out_);
  last_done_ = done;
  last_line_ = now;
}

void ProgressReporter::Finish() {
  if (tty_) std::fprintf(out_, "\n");
  std::fflush(out_);
}

}  // namespace fringe
