#include "pipeline/step_runner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "imaging/atomic_file.h"
#include "imaging/image_io.h"
#include "imaging/json_reader.h"
#include "imaging/option_util.h"
#include "pipeline/file_lock.h"
#include "pipeline/overlay.h"

#ifndef FRINGE_VERSION
#define FRINGE_VERSION "unknown"
#endif

namespace fringe {
namespace {

namespace fs = std::filesystem;

std::uint64_t Fnv1a(const std::string& bytes, std::uint64_t h = 1469598103934665603ull) {
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

// "path size mtime" of the file behind an image reference or grains path.
std::string FileIdentity(const std::string& reference) {
  std::string path = reference;
  try {
    path = ParseImageReference(reference).path;
  } catch (const std::exception&) {
    // Not an image reference (a grains.json, or a misspelt channel): the literal path.
  }
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) return path + " missing";
  const auto mtime = fs::last_write_time(path, ec);
  return path + " " + std::to_string(size) + " " + std::to_string(mtime.time_since_epoch().count());
}

// The grain count of grains_path if it exists and carries `hash`.
std::optional<int> GrainsWithHash(const std::string& grains_path, const std::string& hash) {
  std::error_code ec;
  if (!fs::exists(grains_path, ec)) return std::nullopt;
  try {
    const nlohmann::json old = LoadJsonFile(grains_path);
    if (old.contains("provenance") && old["provenance"].value("hash", "") == hash) {
      return static_cast<int>(old["grains"].size());
    }
  } catch (const std::exception&) {
    // Unreadable: not done.
  }
  return std::nullopt;
}

struct Worker {
  StepImages images;  // buffers reused from step to step
};

StepOutcome RunOne(const Experiment& experiment,
                   const ExperimentStep& step,
                   const std::string& out_dir,
                   const StepRunOptions& options,
                   Worker* worker) {
  StepOutcome outcome;
  outcome.index = step.index;
  const std::string dir = StepDir(out_dir, step.index);
  const std::string grains_path = dir + "/grains.json";
  const std::string hash = StepInputHash(experiment, step, options);
  // One process at a time on a step (shards or runs sharing the folder): the second waits, then
  // finds the step done.
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    outcome.status = StepStatus::kFailed;
    outcome.error = dir + ": cannot create: " + ec.message();
    return outcome;
  }
  FileLock lock;
  try {
    lock = FileLock::Wait(dir + "/.lock", FileLock::Mode::kExclusive);
  } catch (const std::exception& e) {
    outcome.status = StepStatus::kFailed;
    outcome.error = e.what();
    return outcome;
  }
  // Resume: the same inputs made this file before.
  if (const std::optional<int> grains = GrainsWithHash(grains_path, hash)) {
    outcome.status = StepStatus::kResumed;
    outcome.grains_path = grains_path;
    outcome.grains = *grains;
    return outcome;
  }
  const auto start = std::chrono::steady_clock::now();
  try {
    StepResult result;
    nlohmann::json inputs = nlohmann::json::object();
    const cv::Mat* overlay_base = nullptr;
    std::optional<GradientOperator> g2_operator;  // what made the grains' G^2, if known
    if (step.images) {
      StepImages& im = worker->images;
      std::string first;
      cv::Size first_size;
      auto load = [&](const std::string& ref, const char* name, cv::Mat* m) {
        if (ref.empty()) {
          m->release();
          return;
        }
        const std::string path = ResolveExperimentPath(experiment, ref);
        ReadImageInto(path, m);
        if (first.empty()) {
          first = path;
          first_size = m->size();
        } else if (m->size() != first_size) {
          throw std::runtime_error(
              "images differ in size: " + first + " is " + std::to_string(first_size.width) +
              " x " + std::to_string(first_size.height) + " px, " + path + " is " +
              std::to_string(m->cols) + " x " + std::to_string(m->rows) + " px");
        }
        inputs[name] = {{"file", path}, {"width", m->cols}, {"height", m->rows}};
      };
      load(step.images->white, "white", &im.white);
      load(step.images->polarized, "polarized", &im.polarized);
      load(step.images->uv, "uv", &im.uv);
      result = DetectStep(im, options.detect);
      overlay_base = &im.white;
      g2_operator = options.detect.g2.gradient_operator;
    } else {
      const std::string path = ResolveExperimentPath(experiment, step.grains);
      const nlohmann::json grains = LoadJsonFile(path);
      result.grains = GrainsFromJson(grains, path);
      g2_operator = G2OperatorFromGrainsJson(grains, path);
      inputs["grains"] = path;
    }
    if (options.calibration) {
      const std::string mismatch = G2OperatorMismatch(*options.calibration, g2_operator);
      if (!mismatch.empty()) throw std::runtime_error("--calibration: " + mismatch);
      ApplyCalibration(*options.calibration, g2_operator, &result.grains);
    }
    nlohmann::json j = GrainsToJson(result, options.detect, inputs);
    if (g2_operator && !result.g2_summary) j["g2_operator"] = ToString(*g2_operator);
    j["step"] = {{"index", step.index}, {"strain", step.strain}, {"direction", step.direction}};
    j["provenance"] = {{"hash", hash}, {"fringe_version", FRINGE_VERSION}};
    WriteFileAtomic(grains_path, j.dump(1) + "\n");
    if (overlay_base != nullptr && !overlay_base->empty() &&
        std::find(options.overlay_steps.begin(), options.overlay_steps.end(), step.index) !=
            options.overlay_steps.end()) {
      WriteImage(dir + "/overlay.png",
                 DrawOverlay(*overlay_base, result.grains, options.overlay_px));
    }
    outcome.grains_path = grains_path;
    outcome.grains = static_cast<int>(result.grains.size());
  } catch (const std::exception& e) {
    outcome.status = StepStatus::kFailed;
    outcome.error = e.what();
  }
  outcome.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return outcome;
}

}  // namespace

std::string ToString(StepStatus status) {
  switch (status) {
    case StepStatus::kDone:
      return "done";
    case StepStatus::kResumed:
      return "resumed";
    case StepStatus::kFailed:
      return "failed";
  }
  return "?";
}

void StepRunOptions::Check() const {
  if (threads < 1 || threads > 256) {
    ThrowOptionError("StepRunOptions", "threads", std::to_string(threads), "in [1, 256]");
  }
  if (overlay_px < 64 || overlay_px > 65535) {
    ThrowOptionError("StepRunOptions", "overlay_px", std::to_string(overlay_px), "in [64, 65535]");
  }
  detect.Check();
}

std::optional<int> DoneStepGrains(const Experiment& experiment,
                                  const ExperimentStep& step,
                                  const std::string& out_dir,
                                  const StepRunOptions& options) {
  return GrainsWithHash(StepDir(out_dir, step.index) + "/grains.json",
                        StepInputHash(experiment, step, options));
}

std::string StepDir(const std::string& out_dir, int index) {
  char name[32];
  std::snprintf(name, sizeof name, "step_%05d", index);
  return (fs::path(out_dir) / "steps" / name).string();
}

std::string StepInputHash(const Experiment& experiment,
                          const ExperimentStep& step,
                          const StepRunOptions& options) {
  std::string key = std::string("fringe ") + FRINGE_VERSION + "\n";
  key += StepOptionsToJson(options.detect).dump() + "\n";
  key += "calibration " + std::to_string(options.calibration.has_value()) + " " +
         std::to_string(Fnv1a(options.calibration_text)) + "\n";
  if (step.images) {
    for (const std::string* ref :
         {&step.images->white, &step.images->polarized, &step.images->uv}) {
      key += ref->empty() ? "-\n" : FileIdentity(ResolveExperimentPath(experiment, *ref)) + "\n";
    }
  } else {
    key += "grains " + FileIdentity(ResolveExperimentPath(experiment, step.grains)) + "\n";
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(Fnv1a(key)));
  return hex;
}

std::vector<StepOutcome> RunSteps(const Experiment& experiment,
                                  const std::string& out_dir,
                                  const StepRunOptions& options,
                                  const std::vector<size_t>& which) {
  options.Check();
  std::vector<size_t> todo = which;
  if (todo.empty()) {
    for (size_t i = 0; i < experiment.steps.size(); ++i) todo.push_back(i);
  }
  for (size_t i : todo) {
    if (i >= experiment.steps.size()) {
      throw std::invalid_argument("RunSteps: step position " + std::to_string(i) +
                                  " is past the manifest's " +
                                  std::to_string(experiment.steps.size()) + " steps");
    }
  }
  std::error_code ec;
  fs::create_directories(fs::path(out_dir) / "steps", ec);
  if (ec) throw std::runtime_error(out_dir + "/steps: cannot create: " + ec.message());

  std::vector<StepOutcome> outcomes(todo.size());
  std::atomic<size_t> next{0};
  std::mutex mutex;
  StepRunProgress progress;
  progress.total = static_cast<int>(todo.size());
  const auto start = std::chrono::steady_clock::now();
  auto work = [&] {
    Worker worker;
    while (true) {
      const size_t k = next.fetch_add(1);
      if (k >= todo.size()) return;
      StepOutcome o = RunOne(experiment, experiment.steps[todo[k]], out_dir, options, &worker);
      std::lock_guard<std::mutex> lock(mutex);
      ++progress.done;
      progress.failed += o.status == StepStatus::kFailed;
      progress.resumed += o.status == StepStatus::kResumed;
      progress.elapsed_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      if (options.progress) options.progress(progress, o);
      outcomes[k] = std::move(o);
    }
  };
  const int n = std::min<int>(options.threads, static_cast<int>(todo.size()));
  std::vector<std::thread> threads;
  for (int t = 1; t < n; ++t) threads.emplace_back(work);
  work();
  for (std::thread& t : threads) t.join();
  return outcomes;
}

}  // namespace fringe
