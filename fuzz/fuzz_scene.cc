// The scene loader (imaging/synthetic/scene.h): ParseJson, then SceneFromJson. A scene it accepts
// must survive SceneToJson and SceneFromJson again (what SaveScene writes, LoadScene reads).
#include "fuzz/fuzz_util.h"
#include "imaging/synthetic/scene.h"
#include "util/json_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fringe::fuzz::ExpectClearError("scene", [&] {
    const fringe::Scene scene = fringe::SceneFromJson(
        fringe::ParseJson(fringe::fuzz::Text(data, size), "scene.json"), "scene.json");
    fringe::fuzz::ExpectNoError("scene", "reading back SceneToJson", [&] {
      fringe::SceneFromJson(fringe::SceneToJson(scene), "written scene");
    });
  });
  return 0;
}
