// Progress of a long run on stderr: on a terminal one bar redrawn in place with the rate and the
// time left; otherwise (a log file, CI) a plain line every `line_every` items or 10 s.
#ifndef FRINGE_PIPELINE_PROGRESS_H_
#define FRINGE_PIPELINE_PROGRESS_H_

#include <chrono>
#include <cstdio>
#include <string>

namespace fringe {

class ProgressReporter {
 public:
  // `what` names the items ("steps"); `tty`: -1 asks isatty(stderr), 0/1 force it.
  ProgressReporter(std::string what, int total, int tty = -1, std::FILE* out = stderr);
  // Items done so far (including skipped ones), and how many of them were skipped (their time
  // does not count in the rate) and failed.
  void Update(int done, int skipped, int failed);
  void Finish();  // ends the bar's line

  // "1:02:03" / "2:03" / "5 s".
  static std::string FormatDuration(double seconds);
  // The text of one update (no "\r"), e.g. "[#####-----] 50/100 steps, 2.0 steps/s, ETA 25 s".
  std::string Line(int done, int skipped, int failed, double elapsed_s) const;

 private:
  std::string what_;
  int total_;
  bool tty_;
  std::FILE* out_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_line_;
  int last_done_ = -1;
  int line_every_;
};

}  // namespace fringe

#endif  // FRINGE_PIPELINE_PROGRESS_H_
