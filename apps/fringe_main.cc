// fringe: the one command. Dispatches to a subcommand's Run* function with the remaining
// arguments, so each subcommand owns its CLI11 parser and its --help.
#include <csignal>
#include <cstring>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

#include "apps/command_util.h"
#include "apps/commands.h"
#include "imaging/image_buffer.h"

namespace {

struct Subcommand {
  std::vector<std::string> path;  // e.g. {"synth", "render"}
  const char* summary;
  std::function<int(int, char**)> run;
};

const std::vector<Subcommand>& Subcommands() {
  static const std::vector<Subcommand> kCommands = {
      // "avalanches global" before "avalanches": the two-word entry is tried first.
      {{"avalanches", "global"},
       "an energy signal (strain, energy) to global avalanches and their statistics",
       fringe::RunAvalanchesGlobal},
      {{"avalanches"},
       "global and local avalanches of a run (tracks, contacts, steps) and statistics",
       fringe::RunAvalanches},
      {{"bench", "accuracy"},
       "time every accuracy knob against truth; Pareto tables per stage",
       fringe::RunBenchAccuracy},
      {{"bench", "g2-operators"},
       "rank the G2 operators by how well G2 orders the load on noisy, JPEG and aliased disks",
       fringe::RunBenchG2Operators},
      {{"calibrate"},
       "fit G2 against pressure: pairs, loaded-grain images or rendered disks",
       fringe::RunCalibrate},
      {{"detect"}, "one step's images to grains.json: centres, G2, orientation", fringe::RunDetect},
      {{"forces"},
       "contact forces fitted to a polarized image's fringes (the renderer run backwards)",
       fringe::RunForces},
      {{"import", "dem"},
       "a LAMMPS / LIGGGHTS run (dumps) to tracks, contacts, steps and energy tables",
       fringe::RunImportDem},
      {{"synth", "calibration-study"},
       "render disks at several camera scales and blurs: where each G2 model holds",
       fringe::RunSynthCalibrationStudy},
      {{"manifest"},
       "a folder of images named by a pattern, and walls per step, to experiment.json",
       fringe::RunManifest},
      {{"process"},
       "an experiment to tracks, avalanches and report.html: parallel, resumable",
       fringe::RunProcess},
      {{"report"},
       "avalanches and report.html of a folder of tables (a simulation import, fringe track)",
       fringe::RunReport},
      {{"slurm"},
       "a process run in shards as SLURM batch scripts (a job array, then a merge); --submit",
       fringe::RunSlurm},
      {{"synth", "packing"},
       "make a relaxed random bidisperse packing scene (scene.json)",
       fringe::RunSynthPacking},
      {{"synth", "render"},
       "render a scene's white, polarized and UV images and truth.json",
       fringe::RunSynthRender},
      {{"synth", "render-sequence"},
       "render every step of a synth sequence into images and an image manifest",
       fringe::RunSynthRenderSequence},
      {{"synth", "scene"},
       "one step of a DEM run (fringe import dem) as a scene with its contact forces",
       fringe::RunSynthScene},
      {{"synth", "sequence"},
       "quasi-static pure shear of a packing: step scenes, truths and experiment.json",
       fringe::RunSynthSequence},
      {{"track"},
       "link grains across an experiment's steps: tracks, contacts, Z (tracks.csv, ...)",
       fringe::RunTrack},
  };
  return kCommands;
}

void PrintHelp(std::ostream& out, const std::string& prefix) {
  out << "fringe " << FRINGE_VERSION
      << ": photoelastic granular images to grain measurements and avalanche statistics\n\n"
      << "Usage: fringe " << (prefix.empty() ? "" : prefix + " ") << "<command> [options]\n\n"
      << "Commands:\n";
  for (const auto& c : Subcommands()) {
    std::string name = c.path[0] + (c.path.size() > 1 ? " " + c.path[1] : "");
    if (!prefix.empty() && c.path[0] != prefix) continue;
    out << "  " << name << std::string(name.size() < 25 ? 25 - name.size() : 1, ' ') << c.summary
        << "\n";
  }
  out << "\nRun 'fringe <command> --help' for a command's options.\n"
      << "Exit codes: 0 success, 1 runtime failure, 2 usage error.\n";
}

bool IsHelp(const char* arg) {
  return std::strcmp(arg, "--help") == 0 || std::strcmp(arg, "-h") == 0 ||
         std::strcmp(arg, "help") == 0;
}

}  // namespace

int main(int argc, char** argv) {
  // Every cv::Mat OpenCV allocates for us (the temporaries of blur, threshold, DFT, ...) on the
  // huge-page allocator too: full-frame temporaries are allocated and freed every step, and in
  // 4 KiB pages their first touch cost fringe process ~15 % of its throughput (BM_Process...).
  cv::Mat::setDefaultAllocator(fringe::LargeImageAllocator());
  // Past a file-size limit (ulimit -f, RLIMIT_FSIZE) a write fails with EFBIG and the command
  // reports it, removes its temporary and keeps the earlier file; the default SIGXFSZ would
  // kill it with a core dump instead.
  std::signal(SIGXFSZ, SIG_IGN);
  if (argc < 2) {
    PrintHelp(std::cerr, "");
    return fringe::kExitUsage;
  }
  if (IsHelp(argv[1])) {
    PrintHelp(std::cout, "");
    return fringe::kExitOk;
  }
  if (std::strcmp(argv[1], "--version") == 0) {
    std::cout << "fringe " << FRINGE_VERSION << "\n";
    return fringe::kExitOk;
  }
  const std::string group = argv[1];
  bool group_known = false;
  for (const auto& c : Subcommands()) {
    if (c.path[0] != group) continue;
    group_known = true;
    if (c.path.size() == 1) {
      // "fringe detect" as its argv[0], so messages name the whole command.
      std::string name = "fringe " + group;
      std::vector<char*> args{name.data()};
      for (int i = 2; i < argc; ++i) args.push_back(argv[i]);
      return c.run(static_cast<int>(args.size()), args.data());
    }
    if (argc >= 3 && c.path[1] == argv[2]) {
      // Give the subcommand a combined name, "fringe synth render", as its argv[0].
      std::string name = "fringe " + group + " " + c.path[1];
      std::vector<char*> args{name.data()};
      for (int i = 3; i < argc; ++i) args.push_back(argv[i]);
      return c.run(static_cast<int>(args.size()), args.data());
    }
  }
  if (group_known) {
    if (argc >= 3 && IsHelp(argv[2])) {
      PrintHelp(std::cout, group);
      return fringe::kExitOk;
    }
    std::cerr << "fringe " << group << ": usage error: "
              << (argc >= 3 ? "unknown command '" + std::string(argv[2]) + "'"
                            : std::string("a command is required"))
              << " (see 'fringe " << group << " --help')\n";
    return fringe::kExitUsage;
  }
  std::cerr << "fringe: usage error: unknown command '" << group << "' (see 'fringe --help')\n";
  return fringe::kExitUsage;
}
