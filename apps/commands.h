// Entry points of the fringe subcommands, one file each. argv[0] is the subcommand's own name.
#ifndef FRINGE_APPS_COMMANDS_H_
#define FRINGE_APPS_COMMANDS_H_

namespace fringe {

int RunDetect(int argc, char** argv);        // fringe detect
int RunSynthPacking(int argc, char** argv);  // fringe synth packing
int RunSynthRender(int argc, char** argv);   // fringe synth render

}  // namespace fringe

#endif  // FRINGE_APPS_COMMANDS_H_
