#include "pipeline/step_runner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "imaging/image_io.h"
#include "pipeline/overlay.h"
#include "tracking/contacts.h"
#include "util/atomic_file.h"
#include "util/content_hash.h"
#include "util/file_lock.h"
#include "util/json_reader.h"
#include "util/option_util.h"

#ifndef FRINGE_VERSION
#define FRINGE_VERSION "unknown"
#endif

namespace fringe {
namespace {

namespace fs = std::filesystem;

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

bool HasPolarized(const ExperimentStep& step) {
  return step.images && !step.images->polarized.empty();
}

// The hash forces.json of unit[i] must carry: the forces options and every step of the chain up
// to it (its warm start came through them).
std::string ForcesHash(const Experiment& experiment,
                       const std::vector<size_t>& unit,
                       size_t i,
                       const StepRunOptions& options) {
  std::string key = std::string("fringe ") + FRINGE_VERSION + "\nforces " + options.forces->text +
                    "\nchain " + std::to_string(options.forces->chain_steps) + "\n";
  for (size_t k = 0; k <= i; ++k) {
    key += std::to_string(unit[k]) + " " +
           StepInputHash(experiment, experiment.steps[unit[k]], options) + "\n";
  }
  return HashHex(key);
}

// The forces of a unit's steps, in order, on a tracker and a forces stage of the unit's own:
// the first step cold, each next one warm-started from the one before. `outcomes` are the
// unit's detection outcomes; a step whose forces fail becomes kFailed with the reason.
void RunUnitForces(const Experiment& experiment,
                   const std::vector<size_t>& unit,
                   const std::string& out_dir,
                   const StepRunOptions& options,
                   int fit_threads,
                   std::vector<StepOutcome>* outcomes) {
  const StepForcesOptions& f = *options.forces;
  Tracker tracker(experiment.px_per_mm, f.track);
  ForcesStageConfig config = f.config;
  config.fit.threads = fit_threads;
  ForcesStage stage(config, experiment.px_per_mm);
  for (size_t i = 0; i < unit.size(); ++i) {
    StepOutcome& o = (*outcomes)[i];
    if (o.status == StepStatus::kFailed) continue;
    const ExperimentStep& step = experiment.steps[unit[i]];
    try {
      Experiment one = experiment;
      one.steps = {step};
      one.steps[0].images.reset();
      one.steps[0].grains = fs::absolute(o.grains_path).string();
      const LoadedStep loaded = LoadStep(one, 0, f.track);
      if (!HasPolarized(step)) {
        tracker.Add(one.steps[0], loaded.grains);
        continue;
      }
      const auto start = std::chrono::steady_clock::now();
      const cv::Mat polarized =
          ReadImage(ResolveExperimentPath(experiment, step.images->polarized));
      cv::Mat g2_map;
      if (f.track.contacts.confirm) g2_map = ContactG2Map(polarized);
      StepTables tables =
          tracker.Add(one.steps[0], loaded.grains, g2_map.empty() ? nullptr : &g2_map);
      stage.Run(polarized, &tables, StepDir(out_dir, step.index),
                ForcesHash(experiment, unit, i, options));
      o.forces_fitted = true;
      o.forces_seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    } catch (const std::exception& e) {
      o.status = StepStatus::kFailed;
      o.error = std::string("forces: ") + e.what();
    }
  }
}

// A lock on a step's folder that, let go, takes the folder too when nothing was written into it
// (the step failed): a refused run leaves no empty step folders behind.
struct StepFolderLock {
  std::string dir;
  FileLock lock;
  StepFolderLock() = default;
  StepFolderLock(const StepFolderLock&) = delete;
  StepFolderLock& operator=(const StepFolderLock&) = delete;
  ~StepFolderLock() {
    if (dir.empty()) return;
    lock.Release();
    std::error_code ec;
    fs::remove(dir, ec);  // only an empty folder goes
  }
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
  StepFolderLock lock;
  lock.dir = dir;
  try {
    lock.lock = FileLock::Wait(dir + "/.lock", FileLock::Mode::kExclusive);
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
        CheckStepImage(path, name, *m);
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
  if (forces && (forces->chain_steps < 1 || forces->chain_steps > 10000)) {
    ThrowOptionError("StepRunOptions", "forces.chain_steps", std::to_string(forces->chain_steps),
                     "in [1, 10000]");
  }
}

std::optional<int> DoneStepGrains(const Experiment& experiment,
                                  const ExperimentStep& step,
                                  const std::string& out_dir,
                                  const StepRunOptions& options) {
  return GrainsWithHash(StepDir(out_dir, step.index) + "/grains.json",
                        StepInputHash(experiment, step, options));
}

std::vector<std::vector<size_t>> WorkUnits(const std::vector<size_t>& positions,
                                           const StepRunOptions& options) {
  std::vector<std::vector<size_t>> units;
  const size_t k = options.forces ? static_cast<size_t>(options.forces->chain_steps) : 1;
  for (size_t p : positions) {
    if (units.empty() || p / k != units.back().back() / k || p != units.back().back() + 1) {
      units.emplace_back();
    }
    units.back().push_back(p);
  }
  return units;
}

std::vector<bool> UnitStepsDone(const Experiment& experiment,
                                const std::vector<size_t>& unit,
                                const std::string& out_dir,
                                const StepRunOptions& options) {
  std::vector<bool> done(unit.size());
  for (size_t i = 0; i < unit.size(); ++i) {
    const ExperimentStep& step = experiment.steps[unit[i]];
    done[i] = DoneStepGrains(experiment, step, out_dir, options).has_value();
    if (done[i] && options.forces && HasPolarized(step)) {
      done[i] = ForcesJsonHash(StepDir(out_dir, step.index) + "/forces.json") ==
                ForcesHash(experiment, unit, i, options);
    }
  }
  return done;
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
  return HashHex(key);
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

  // Units of work: single steps, or with forces the runs of one chain (worked in order).
  const std::vector<std::vector<size_t>> units = WorkUnits(todo, options);
  std::vector<size_t> first_outcome(units.size());  // where each unit's outcomes go
  for (size_t u = 0, k = 0; u < units.size(); k += units[u].size(), ++u) first_outcome[u] = k;
  std::vector<StepOutcome> outcomes(todo.size());
  std::atomic<size_t> next{0};
  std::mutex mutex;
  StepRunProgress progress;
  progress.total = static_cast<int>(todo.size());
  const auto start = std::chrono::steady_clock::now();
  const int n = std::max(1, std::min<int>(options.threads, static_cast<int>(units.size())));
  // Workers left over (fewer chains than threads) fit each chain's grains in parallel instead.
  const int fit_threads = std::max(1, options.threads / n);
  auto work = [&] {
    Worker worker;
    while (true) {
      const size_t u = next.fetch_add(1);
      if (u >= units.size()) return;
      const std::vector<size_t>& unit = units[u];
      std::vector<StepOutcome> done;
      {
        // One process at a time on a chain (its forces are fitted in order).
        StepFolderLock chain_lock;
        if (options.forces) {
          chain_lock.dir = StepDir(out_dir, experiment.steps[unit.front()].index);
          std::error_code ec;
          fs::create_directories(chain_lock.dir, ec);
          chain_lock.lock =
              FileLock::Wait(chain_lock.dir + "/.chain.lock", FileLock::Mode::kExclusive);
        }
        for (size_t p : unit) {
          done.push_back(RunOne(experiment, experiment.steps[p], out_dir, options, &worker));
        }
        if (options.forces) {
          const std::vector<bool> finished = UnitStepsDone(experiment, unit, out_dir, options);
          if (std::find(finished.begin(), finished.end(), false) != finished.end()) {
            RunUnitForces(experiment, unit, out_dir, options, fit_threads, &done);
          }
        }
      }
      std::lock_guard<std::mutex> lock(mutex);
      for (size_t i = 0; i < done.size(); ++i) {
        StepOutcome& o = done[i];
        ++progress.done;
        progress.failed += o.status == StepStatus::kFailed;
        progress.resumed += o.status == StepStatus::kResumed && !o.forces_fitted;
        progress.elapsed_s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (options.progress) options.progress(progress, o);
        outcomes[first_outcome[u] + i] = std::move(o);
      }
    }
  };
  std::vector<std::thread> threads;
  for (int t = 1; t < n; ++t) threads.emplace_back(work);
  work();
  for (std::thread& t : threads) t.join();
  return outcomes;
}

}  // namespace fringe
