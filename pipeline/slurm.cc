#include "pipeline/slurm.h"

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

#include "calibration/calibration.h"
#include "imaging/step_detector.h"
#include "pipeline/shards.h"
#include "tracking/experiment.h"
#include "util/atomic_file.h"
#include "util/json_reader.h"
#include "util/option_util.h"

extern char** environ;

namespace fringe {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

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
  std::string binary;                     // the fringe the scripts run, absolute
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

// The --config and --calibration of both scripts' fringe process, checked now rather than in
// each of the tasks: " --config ... --calibration ..." (bash-quoted), or "".
std::string ProcessOptionsText(const SlurmOptions& o) {
  std::string text;
  if (!o.config.empty()) {
    if (IsStepOptionsPreset(o.config)) {
      text += " --config " + ShellQuote(o.config);
    } else {
      if (!fs::is_regular_file(o.config)) {
        std::string presets;
        for (const std::string& name : StepOptionsPresetNames()) {
          presets += (presets.empty() ? "" : ", ") + name;
        }
        throw std::runtime_error("--config " + o.config +
                                 ": file does not exist (and is no preset: " + presets + ")");
      }
      CheckOneLine("--config", o.config);
      LoadJsonFile(o.config);  // a syntax error now, not in each of the tasks
      text += " --config " + ShellQuote(AbsolutePath(o.config));
    }
  }
  if (!o.calibration.empty()) {
    if (!fs::is_regular_file(o.calibration)) {
      throw std::runtime_error("--calibration " + o.calibration + ": file does not exist");
    }
    CheckOneLine("--calibration", o.calibration);
    CalibrationFromJson(LoadJsonFile(o.calibration), o.calibration);  // now, not in each task
    text += " --calibration " + ShellQuote(AbsolutePath(o.calibration));
  }
  return text;
}

// Everything the scripts are made of, checked before anything is written.
ScriptParts PlanScripts(const SlurmOptions& o) {
  ScriptParts parts;
  parts.shards = o.shards;
  parts.cpus_per_task = o.cpus_per_task;
  parts.sbatch_lines = SbatchArgLines(o.sbatch_args);
  if (fs::is_directory(o.manifest)) {
    throw std::runtime_error(o.manifest +
                             " is a folder: give its manifest (fringe manifest writes one)");
  }
  const Experiment experiment = LoadExperiment(o.manifest);
  if (static_cast<size_t>(o.shards) > experiment.steps.size()) {
    throw std::runtime_error("--shards " + std::to_string(o.shards) + ": must be <= " +
                             std::to_string(experiment.steps.size()) + ", the steps of " +
                             o.manifest + " (a task per shard, a step at least per task)");
  }
  // A folder already split another way: every task would refuse; say so now.
  if (const std::optional<json> run = ReadRunIdentity(o.out_dir)) {
    const int was = run->at("shards").get<int>();
    if (was > 0 && was != o.shards) {
      throw std::runtime_error(o.out_dir + "/run.json: this folder's run is split into " +
                               std::to_string(was) + " shards: use --shards " +
                               std::to_string(was) + ", or another --out");
    }
  }
  parts.manifest = AbsolutePath(o.manifest);
  CheckOneLine(o.manifest, parts.manifest);
  parts.options = ProcessOptionsText(o);
  parts.binary = fs::absolute(o.fringe_binary).string();
  CheckOneLine("the fringe binary", parts.binary);
  parts.out = AbsolutePath(o.out_dir);
  CheckOneLine("--out", parts.out);
  return parts;
}

}  // namespace

void SlurmOptions::Check() const {
  if (manifest.empty()) ThrowOptionError("SlurmOptions", "manifest", "\"\"", "a file name");
  if (out_dir.empty()) ThrowOptionError("SlurmOptions", "out_dir", "\"\"", "a folder name");
  if (shards < 1 || shards > kMaxShards) {
    ThrowOptionError("SlurmOptions", "shards", std::to_string(shards),
                     "in [1, " + std::to_string(kMaxShards) + "]");
  }
  if (cpus_per_task < 1 || cpus_per_task > kMaxCpusPerTask) {
    ThrowOptionError("SlurmOptions", "cpus_per_task", std::to_string(cpus_per_task),
                     "in [1, " + std::to_string(kMaxCpusPerTask) + "]");
  }
  if (fringe_binary.empty()) {
    ThrowOptionError("SlurmOptions", "fringe_binary", "\"\"", "the fringe binary's path");
  }
}

std::string ShellQuote(const std::string& text) {
  std::string quoted = "'";
  for (char c : text) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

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

SlurmScripts WriteSlurmScripts(const SlurmOptions& options) {
  options.Check();
  const ScriptParts parts = PlanScripts(options);
  SlurmScripts scripts;
  scripts.slurm_dir = parts.out + "/slurm";
  scripts.shards = parts.shards;
  scripts.cpus_per_task = parts.cpus_per_task;
  scripts.array = "0-" + std::to_string(parts.shards - 1);
  for (const std::string& dir : {parts.out, scripts.slurm_dir}) {
    if (fs::exists(dir) && !fs::is_directory(dir)) {
      throw std::runtime_error("--out " + options.out_dir + ": " + dir +
                               " exists and is not a folder");
    }
  }
  scripts.process_path = scripts.slurm_dir + "/process.sbatch";
  scripts.merge_path = scripts.slurm_dir + "/merge.sbatch";
  const std::string process_text = ProcessScript(parts, scripts.process_path, scripts.merge_path);
  const std::string merge_text = MergeScript(parts, scripts.process_path, scripts.merge_path);

  const bool created_out = !fs::exists(parts.out);
  const bool created_slurm = !fs::exists(scripts.slurm_dir);
  std::error_code error;
  try {
    fs::create_directories(scripts.slurm_dir, error);
    if (error) {
      throw std::runtime_error(scripts.slurm_dir +
                               ": cannot create the folder: " + error.message());
    }
    for (const auto& [path, text] : {std::pair{scripts.process_path, process_text},
                                     std::pair{scripts.merge_path, merge_text}}) {
      WriteFileAtomic(path, text);
      fs::permissions(path, fs::perms(0755));
    }
  } catch (...) {
    if (created_out || created_slurm) {
      fs::remove_all(created_out ? parts.out : scripts.slurm_dir, error);
    }
    throw;
  }
  return scripts;
}

SlurmJobs SubmitSlurmScripts(const SlurmScripts& scripts,
                             const std::function<void(long long)>& array_queued) {
  const std::string sbatch = FindOnPath("sbatch");
  if (sbatch.empty()) {
    throw std::runtime_error(
        "--submit: sbatch not found on PATH (SLURM is not installed here); the scripts are in " +
        scripts.slurm_dir + ": submit them on the cluster (docs/cluster.md)");
  }
  SlurmJobs jobs;
  jobs.process = Submit(sbatch, {}, scripts.process_path);
  if (array_queued) array_queued(jobs.process);
  jobs.dependency = "afterok:" + std::to_string(jobs.process);
  try {
    jobs.merge = Submit(sbatch, {"--dependency=" + jobs.dependency}, scripts.merge_path);
  } catch (const std::exception& e) {
    throw std::runtime_error(
        std::string(e.what()) + "; the array job " + std::to_string(jobs.process) +
        " is queued: submit the merge by hand (sbatch --dependency=" + jobs.dependency + " " +
        scripts.merge_path + ") or scancel it");
  }
  jobs.jobs_json = scripts.slurm_dir + "/jobs.json";
  WriteFileAtomic(
      jobs.jobs_json,
      json{{"process", jobs.process}, {"merge", jobs.merge}, {"shards", scripts.shards}}.dump(1) +
          "\n");
  return jobs;
}

}  // namespace fringe
