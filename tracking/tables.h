// The tracking tables (docs/tracking.md): tracks.csv, contacts.csv and steps.csv, plain CSV with
// one header line, no quoting, an empty field for a missing value and numbers as %.10g, so pandas
// reads them with no extra parsing. The listed columns come first, in the contract's order;
// extra columns follow.
#ifndef FRINGE_TRACKING_TABLES_H_
#define FRINGE_TRACKING_TABLES_H_

#include <fstream>
#include <string>
#include <vector>

#include "tracking/tracker.h"

namespace fringe {

// A number as every table writes it: %.10g (std::to_chars general, precision 10) byte for
// byte, about three times faster (the import of a DEM run formats ~10^8 numbers). Nothing for
// NaN or infinities.
void AppendNumber(double v, std::string* out);

// Header lines, each ending in '\n'.
std::string TracksCsvHeader();
std::string ContactsCsvHeader();
std::string StepsCsvHeader();

// Appends rows (each ending in '\n'). px_per_mm converts the _mm columns.
void AppendTracksCsv(const std::vector<TrackRow>& rows, double px_per_mm, std::string* out);
void AppendContactsCsv(const std::vector<ContactRow>& rows, std::string* out);
void AppendStepsCsv(const StepRow& row, std::string* out);

// The three tables of a run in DIR, streamed step by step into temporary files beside their
// destinations; Commit() renames them into place (tracks.csv, contacts.csv, steps.csv). If the
// object is destroyed before Commit() (an error part-way), the temporaries are removed and
// nothing is left in DIR.
class TrackTableFiles {
 public:
  // Throws std::runtime_error naming the folder if it does not exist or a file cannot be opened.
  explicit TrackTableFiles(const std::string& dir);
  ~TrackTableFiles();
  TrackTableFiles(const TrackTableFiles&) = delete;
  TrackTableFiles& operator=(const TrackTableFiles&) = delete;

  void Write(const StepTables& tables, double px_per_mm);
  // The same with the rows already formatted (Append*Csv), for callers that format in parallel.
  void WriteRows(const std::string& tracks, const std::string& contacts, const std::string& steps);
  // Flushes and renames; throws std::runtime_error naming the file on failure.
  void Commit();
  std::vector<std::string> paths() const;  // the final paths

 private:
  struct File {
    std::string path, temporary;
    std::ofstream stream;
  };
  void Put(File* file, const std::string& bytes);
  File files_[3];  // tracks, contacts, steps
  std::string buffer_;
  bool committed_ = false;
};

}  // namespace fringe

#endif  // FRINGE_TRACKING_TABLES_H_
