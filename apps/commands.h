// Entry points of the fringe subcommands, one file each. argv[0] is the subcommand's own name.
#ifndef FRINGE_APPS_COMMANDS_H_
#define FRINGE_APPS_COMMANDS_H_

namespace fringe {

int RunAvalanches(int argc, char** argv);             // fringe avalanches
int RunAvalanchesGlobal(int argc, char** argv);       // fringe avalanches global
int RunBenchAccuracy(int argc, char** argv);          // fringe bench accuracy
int RunBenchG2Operators(int argc, char** argv);       // fringe bench g2-operators
int RunCalibrate(int argc, char** argv);              // fringe calibrate
int RunDetect(int argc, char** argv);                 // fringe detect
int RunForces(int argc, char** argv);                 // fringe forces
int RunImportDem(int argc, char** argv);              // fringe import dem
int RunManifest(int argc, char** argv);               // fringe manifest
int RunProcess(int argc, char** argv);                // fringe process
int RunReport(int argc, char** argv);                 // fringe report
int RunSlurm(int argc, char** argv);                  // fringe slurm
int RunSynthCalibrationStudy(int argc, char** argv);  // fringe synth calibration-study
int RunSynthPacking(int argc, char** argv);           // fringe synth packing
int RunSynthRender(int argc, char** argv);            // fringe synth render
int RunSynthScene(int argc, char** argv);             // fringe synth scene
int RunSynthRenderSequence(int argc, char** argv);    // fringe synth render-sequence
int RunSynthSequence(int argc, char** argv);          // fringe synth sequence
int RunTrack(int argc, char** argv);                  // fringe track

}  // namespace fringe

#endif  // FRINGE_APPS_COMMANDS_H_
