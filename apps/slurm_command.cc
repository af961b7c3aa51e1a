// fringe slurm EXPERIMENT.json --out DIR --shards N: `fringe process` on a SLURM cluster. Writes
// DIR/slurm/process.sbatch, a job array whose task I runs the detection of shard I/N of the
// steps (fringe process --shard), and DIR/slurm/merge.sbatch, the run over all the steps once the
// array has succeeded: every detection is then resumed, and it tracks, finds the avalanches and
// writes the report. With --submit both go to sbatch, the merge after the array
// (docs/cluster.md).
#include <fcntl.h>
#include <poll.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "calibration/calibration.h"
#include "imaging/step_detector.h"
#include "pipeline/shards.h"
#include "tracking/experiment.h"
#include "util/atomic_file.h"
#include "util/json_reader.h"

extern char** environ;

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kMaxCpusPerTask = 256;  // fringe process --threads' bound

// The absolute, lexically normal form of `path`, without a trailing separator.
std::string AbsolutePath(const std::string& path) {
  fs::path p = fs::absolute(path).lexically_normal();
  if (!p.has_filename() && p != p.root_path()) p = p.parent_path();
  return p.string();
}

// Every path goes into one-line comments, #SBATCH lines and the command line.
void CheckOneLine(const std::string& what, const std::string& path) {
  if (path.find_first_of("\r\n") != std::string::npos) {
    throw std::runtime_error(what + ": a path with a line break cannot go into a batch script");
  }
}

// `text` as one bash word: single quotes, each embedded ' written '\''.
std::string ShellQuote(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

// `text` as one word of an #SBATCH line, as sbatch reads them: a backslash keeps the next
// character (so \ " ' # are escaped; an unescaped # starts a comment), double quotes keep spaces.
std::string SbatchQuote(const std::string& text) {
  std::string escaped;
  bool space = false;
  for (char c : text) {
    if (c == '\\' || c == '"' || c == '\'' || c == '#') escaped += '\\';
    space = space || std::isspace(static_cast<unsigned char>(c));
    escaped += c;
  }
  return space ? "\"" + escaped + "\"" : escaped;
}

// A folder in a SLURM filename pattern (--output): % written %%, so only our %A %a %j expand.
std::string PercentEscape(const std::string& text) {
  std::string escaped;
  for (char c : text) escaped += c == '%' ? std::string("%%") : std::string(1, c);
  return escaped;
}

// --sbatch-args as shell words: blanks separate them; '...' keeps its text as is, "..." too but
// for \" and \\; elsewhere a backslash keeps the next character. Nothing is expanded.
std::vector<std::string> SplitShellWords(const std::string& text) {
  std::vector<std::string> words;
  std::string word;
  bool in_word = false;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\'' || c == '"') {
      size_t j = i + 1;
      for (; j < text.size() && text[j] != c; ++j) {
        if (c == '"' && text[j] == '\\' && j + 1 < text.size() &&
            (text[j + 1] == '"' || text[j + 1] == '\\')) {
          ++j;
        }
        word += text[j];
      }
      if (j == text.size()) {
        throw std::runtime_error("--sbatch-args '" + text + "': unmatched " + std::string(1, c));
      }
      i = j;
      in_word = true;
    } else if (c == '\\' && i + 1 < text.size()) {
      word += text[++i];
      in_word = true;
    } else if (std::isspace(static_cast<unsigned char>(c))) {
      if (in_word) words.push_back(word);
      word.clear();
      in_word = false;
    } else {
      word += c;
      in_word = true;
    }
  }
  if (in_word) words.push_back(word);
  return words;
}

// The #SBATCH lines of --sbatch-args: a word beginning with '-' starts an option, the words after
// it that do not are its values ("--partition short -t 01:00:00" is two lines).
std::vector<std::string> SbatchArgLines(const std::string& text) {
  std::vector<std::string> lines;
  for (const std::string& word : SplitShellWords(text)) {
    if (word.find_first_of("\r\n") != std::string::npos) {
      throw std::runtime_error("--sbatch-args: a word with a line break cannot go into #SBATCH");
    }
    if (!word.empty() && word[0] == '-') {
      const std::string name = word.substr(0, word.find('='));
      if (name == "--array" || (word.size() >= 2 && word[1] == 'a')) {
        throw std::runtime_error("--sbatch-args: " + word +
                                 ": the array is --shards (one task a shard)");
      }
      lines.push_back("#SBATCH " + SbatchQuote(word));
    } else if (lines.empty()) {
      throw std::runtime_error("--sbatch-args: '" + word +
                               "' comes before any option (options begin with '-')");
    } else {
      lines.back() += " " + SbatchQuote(word);
    }
  }
  return lines;
}

// The first executable `name` in a folder of $PATH (an empty entry is the current folder), or "".
std::string FindOnPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return "";
  const std::string folders = path;
  for (size_t start = 0;;) {
    const size_t end = folders.find(':', start);
    std::string folder = folders.substr(start, end == std::string::npos ? end : end - start);
    if (folder.empty()) folder = ".";
    const std::string candidate = folder + "/" + name;
    std::error_code error;
    if (fs::is_regular_file(candidate, error) && ::access(candidate.c_str(), X_OK) == 0) {
      return candidate;
    }
    if (end == std::string::npos) return "";
    start = end + 1;
  }
}

struct ProgramResult {
  int exit_code = -1;  // -1 if it did not exit normally
  std::string out;
  std::string err;
};

// Runs `program` with `args` (no shell), stdin from /dev/null, capturing stdout and stderr.
ProgramResult RunProgram(const std::string& program, const std::vector<std::string>& args) {
  int out_pipe[2], err_pipe[2];
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) {
    throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  }
  if (::pipe2(err_pipe, O_CLOEXEC) != 0) {
    const int e = errno;
    ::close(out_pipe[0]);
    ::close(out_pipe[1]);
    throw std::runtime_error(std::string("pipe: ") + std::strerror(e));
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, out_pipe[1], 1);
  posix_spawn_file_actions_adddup2(&actions, err_pipe[1], 2);
  std::vector<char*> argv{const_cast<char*>(program.c_str())};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = ::posix_spawn(&pid, program.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(out_pipe[1]);
  ::close(err_pipe[1]);
  ProgramResult r;
  if (spawned != 0) {
    ::close(out_pipe[0]);
    ::close(err_pipe[0]);
    throw std::runtime_error(program + ": cannot run: " + std::strerror(spawned));
  }
  // Both pipes at once, so a child that fills one while we wait on the other cannot block.
  pollfd fds[2] = {{out_pipe[0], POLLIN, 0}, {err_pipe[0], POLLIN, 0}};
  std::string* sinks[2] = {&r.out, &r.err};
  int open_pipes = 2;
  while (open_pipes > 0) {
    if (::poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (int k = 0; k < 2; ++k) {
      if (fds[k].fd < 0 || fds[k].revents == 0) continue;
      char buffer[4096];
      const ssize_t n = ::read(fds[k].fd, buffer, sizeof buffer);
      if (n > 0) {
        sinks[k]->append(buffer, static_cast<size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        ::close(fds[k].fd);
        fds[k].fd = -1;
        --open_pipes;
      }
    }
  }
  for (const pollfd& f : fds) {
    if (f.fd >= 0) ::close(f.fd);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// sbatch's message on one line: its lines joined by "; ".
std::string OneLine(const std::string& text) {
  std::string line;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string::npos) end = text.size();
    std::string part = text.substr(start, end - start);
    while (!part.empty() && std::isspace(static_cast<unsigned char>(part.back()))) part.pop_back();
    if (!part.empty()) line += (line.empty() ? "" : "; ") + part;
    start = end + 1;
  }
  return line.empty() ? "(no message)" : line;
}

// `sbatch --parsable [args] script`: the job id (its first line up to ';', "id;cluster").
long long Submit(const std::string& sbatch,
                 const std::vector<std::string>& args,
                 const std::string& script) {
  std::vector<std::string> all{"--parsable"};
  all.insert(all.end(), args.begin(), args.end());
  all.push_back(script);
  const ProgramResult r = RunProgram(sbatch, all);
  std::string command = "sbatch";
  for (const std::string& a : all) command += " " + a;
  if (r.exit_code != 0) {
    throw std::runtime_error(command + " failed (exit " + std::to_string(r.exit_code) +
                             "): " + OneLine(r.err));
  }
  std::string id = r.out.substr(0, r.out.find_first_of(";\n"));
  while (!id.empty() && std::isspace(static_cast<unsigned char>(id.back()))) id.pop_back();
  if (id.empty() || id.size() > 18 || id.find_first_not_of("0123456789") != std::string::npos) {
    throw std::runtime_error(command + " printed no job id: " + OneLine(r.out));
  }
  return std::stoll(id);
}

struct ScriptParts {
  std::string binary;                     // the running fringe, absolute
  std::string manifest;                   // absolute
  std::string out;                        // absolute
  std::string options;                    // " --config ... --calibration ..." (bash-quoted), or ""
  std::vector<std::string> sbatch_lines;  // from --sbatch-args
  int shards = 1;
  int cpus_per_task = 1;
};

std::string SubmitByHand(const std::string& process_script, const std::string& merge_script) {
  return "#   jobid=$(sbatch --parsable " + ShellQuote(process_script) + ")\n" +
         "#   sbatch --dependency=afterok:${jobid%%;*} " + ShellQuote(merge_script) + "\n";
}

std::string Header(const ScriptParts& p,
                   const std::string& job_name,
                   const std::string& array,
                   const std::string& output_name) {
  std::string s = "#SBATCH --job-name=" + job_name + "\n";
  if (!array.empty()) s += "#SBATCH --array=" + array + "\n";
  s += "#SBATCH --cpus-per-task=" + std::to_string(p.cpus_per_task) + "\n";
  s +=
      "#SBATCH " + SbatchQuote("--output=" + PercentEscape(p.out) + "/slurm/" + output_name) + "\n";
  for (const std::string& line : p.sbatch_lines) s += line + "\n";
  return s + "set -euo pipefail\n";
}

// The command both scripts end with: fringe process on the run, `extra` after the options.
std::string ProcessCommand(const ScriptParts& p, const std::string& extra) {
  return ShellQuote(p.binary) + " process " + ShellQuote(p.manifest) + " --out " +
         ShellQuote(p.out) + p.options + extra + " --threads \"${SLURM_CPUS_PER_TASK:-1}\"\n";
}

std::string ProcessScript(const ScriptParts& p,
                          const std::string& process_script,
                          const std::string& merge_script) {
  const std::string n = std::to_string(p.shards);
  std::string s = "#!/bin/bash\n";
  s += "# fringe slurm (fringe " FRINGE_VERSION "): the detection of the steps of\n";
  s += "# " + p.manifest + " in " + n + " shards, array task I running shard I/" + n + ".\n";
  s += "# Submit it, then merge.sbatch after it (fringe slurm --submit does both):\n";
  s += SubmitByHand(process_script, merge_script);
  s += Header(p, "fringe-process", "0-" + std::to_string(p.shards - 1), "process_%A_%a.out");
  return s + ProcessCommand(p, " --shard \"${SLURM_ARRAY_TASK_ID}/" + n + "\"");
}

std::string MergeScript(const ScriptParts& p,
                        const std::string& process_script,
                        const std::string& merge_script) {
  std::string s = "#!/bin/bash\n";
  s += "# fringe slurm (fringe " FRINGE_VERSION "): the merge of process.sbatch's " +
       std::to_string(p.shards) + " shards: fringe process\n";
  s += "# over all the steps, which resumes every detection the array did, then tracks, finds\n";
  s += "# the avalanches and writes report.html. Submit it with\n";
  s += "# --dependency=afterok:<array job id> of process.sbatch:\n";
  s += SubmitByHand(process_script, merge_script);
  s += "# If a task fails, afterok never holds and this job stays pending: scancel it, rerun the\n";
  s += "# failed tasks (sbatch --array=I,J process.sbatch) and submit this again, or submit it\n";
  s += "# alone: it detects the steps still missing itself.\n";
  s += Header(p, "fringe-merge", "", "merge_%j.out");
  return s + ProcessCommand(p, "");
}

}  // namespace

int RunSlurm(int argc, char** argv) {
  CLI::App app(
      "Write the SLURM batch scripts of a fringe process run split into shards: DIR/slurm/"
      "process.sbatch (a job array, one shard of the steps' detection a task) and "
      "DIR/slurm/merge.sbatch (tracking, avalanches, report after the array); --submit submits "
      "both (docs/cluster.md).",
      argv[0]);
  std::string manifest, out, config, calibration, sbatch_args;
  int shards = 0;
  int cpus_per_task = 1;
  bool submit = false;
  app.add_option("experiment", manifest, "experiment manifest (fringe.experiment/1)")->required();
  app.add_option("--out", out, "output folder of the run; the scripts go to DIR/slurm")->required();
  app.add_option("--shards", shards, "array tasks, each detecting 1/N of the steps (1 to steps)")
      ->required();
  app.add_option("--config", config,
                 "fringe process options JSON, or a detection preset name (default, fast)");
  app.add_option("--calibration", calibration, "calibration.json (fringe calibrate)");
  app.add_option("--sbatch-args", sbatch_args,
                 "sbatch options for both scripts, one #SBATCH line per option, e.g. "
                 "'--partition short -t 01:00:00 --mem=4G' (give negative values as --opt=-1)");
  app.add_option("--cpus-per-task", cpus_per_task,
                 "CPUs of each task, its fringe process --threads (default 1)");
  app.add_flag("--submit", submit,
               "submit with sbatch: the array, then the merge with --dependency=afterok");
  return RunCommand(app, argc, argv, [&] {
    // Everything is checked before anything is written.
    if (shards < 1 || shards > kMaxShards) {
      throw std::runtime_error("--shards " + std::to_string(shards) + ": must be in [1, " +
                               std::to_string(kMaxShards) + "]");
    }
    if (cpus_per_task < 1 || cpus_per_task > kMaxCpusPerTask) {
      throw std::runtime_error("--cpus-per-task " + std::to_string(cpus_per_task) +
                               ": must be in [1, " + std::to_string(kMaxCpusPerTask) +
                               "] (fringe process --threads)");
    }
    ScriptParts parts;
    parts.shards = shards;
    parts.cpus_per_task = cpus_per_task;
    parts.sbatch_lines = SbatchArgLines(sbatch_args);
    if (fs::is_directory(manifest)) {
      throw std::runtime_error(manifest +
                               " is a folder: give its manifest (fringe manifest writes one)");
    }
    const Experiment experiment = LoadExperiment(manifest);
    if (static_cast<size_t>(shards) > experiment.steps.size()) {
      throw std::runtime_error("--shards " + std::to_string(shards) + ": must be <= " +
                               std::to_string(experiment.steps.size()) + ", the steps of " +
                               manifest + " (a task per shard, a step at least per task)");
    }
    // A folder already split another way: every task would refuse; say so now.
    if (const std::optional<json> run = ReadRunIdentity(out)) {
      const int was = run->at("shards").get<int>();
      if (was > 0 && was != shards) {
        throw std::runtime_error(out + "/run.json: this folder's run is split into " +
                                 std::to_string(was) + " shards: use --shards " +
                                 std::to_string(was) + ", or another --out");
      }
    }
    parts.manifest = AbsolutePath(manifest);
    CheckOneLine(manifest, parts.manifest);
    if (!config.empty()) {
      if (IsStepOptionsPreset(config)) {
        parts.options += " --config " + ShellQuote(config);
      } else {
        if (!fs::is_regular_file(config)) {
          std::string presets;
          for (const std::string& name : StepOptionsPresetNames()) {
            presets += (presets.empty() ? "" : ", ") + name;
          }
          throw std::runtime_error("--config " + config +
                                   ": file does not exist (and is no preset: " + presets + ")");
        }
        CheckOneLine("--config", config);
        LoadJsonFile(config);  // a syntax error now, not in each of the tasks
        parts.options += " --config " + ShellQuote(AbsolutePath(config));
      }
    }
    if (!calibration.empty()) {
      if (!fs::is_regular_file(calibration)) {
        throw std::runtime_error("--calibration " + calibration + ": file does not exist");
      }
      CheckOneLine("--calibration", calibration);
      CalibrationFromJson(LoadJsonFile(calibration), calibration);  // now, not in each task
      parts.options += " --calibration " + ShellQuote(AbsolutePath(calibration));
    }
    std::error_code error;
    parts.binary = fs::read_symlink("/proc/self/exe", error).string();
    if (error) {
      throw std::runtime_error("/proc/self/exe: cannot find the fringe binary: " + error.message());
    }
    CheckOneLine("the fringe binary", parts.binary);
    parts.out = AbsolutePath(out);
    CheckOneLine("--out", parts.out);
    const std::string slurm_dir = parts.out + "/slurm";
    for (const std::string& dir : {parts.out, slurm_dir}) {
      if (fs::exists(dir) && !fs::is_directory(dir)) {
        throw std::runtime_error("--out " + out + ": " + dir + " exists and is not a folder");
      }
    }
    const std::string process_path = slurm_dir + "/process.sbatch";
    const std::string merge_path = slurm_dir + "/merge.sbatch";
    const std::string process_text = ProcessScript(parts, process_path, merge_path);
    const std::string merge_text = MergeScript(parts, process_path, merge_path);

    const bool created_out = !fs::exists(parts.out);
    const bool created_slurm = !fs::exists(slurm_dir);
    try {
      fs::create_directories(slurm_dir, error);
      if (error) {
        throw std::runtime_error(slurm_dir + ": cannot create the folder: " + error.message());
      }
      for (const auto& [path, text] :
           {std::pair{process_path, process_text}, std::pair{merge_path, merge_text}}) {
        WriteFileAtomic(path, text);
        fs::permissions(path, fs::perms(0755));
      }
    } catch (...) {
      if (created_out || created_slurm) fs::remove_all(created_out ? parts.out : slurm_dir, error);
      throw;
    }
    const std::string array = "0-" + std::to_string(shards - 1);
    std::printf("wrote      %s (array %s, %d CPU%s a task)\n", process_path.c_str(), array.c_str(),
                cpus_per_task, cpus_per_task == 1 ? "" : "s");
    std::printf("wrote      %s\n", merge_path.c_str());
    std::fflush(stdout);
    if (!submit) return;

    const std::string sbatch = FindOnPath("sbatch");
    if (sbatch.empty()) {
      throw std::runtime_error(
          "--submit: sbatch not found on PATH (SLURM is not installed here); the scripts are in " +
          slurm_dir + ": submit them on the cluster (docs/cluster.md)");
    }
    const long long process_job = Submit(sbatch, {}, process_path);
    std::printf("process job %lld (array %s, %d tasks)\n", process_job, array.c_str(), shards);
    std::fflush(stdout);
    const std::string dependency = "afterok:" + std::to_string(process_job);
    long long merge_job = 0;
    try {
      merge_job = Submit(sbatch, {"--dependency=" + dependency}, merge_path);
    } catch (const std::exception& e) {
      throw std::runtime_error(
          std::string(e.what()) + "; the array job " + std::to_string(process_job) +
          " is queued: submit the merge by hand (sbatch --dependency=" + dependency + " " +
          merge_path + ") or scancel it");
    }
    std::printf("merge job %lld (%s)\n", merge_job, dependency.c_str());
    WriteFileAtomic(
        slurm_dir + "/jobs.json",
        json{{"process", process_job}, {"merge", merge_job}, {"shards", shards}}.dump(1) + "\n");
  });
}

}  // namespace fringe
