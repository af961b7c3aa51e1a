# fringe::util: the floor every Fringe library stands on. Strict JSON reading (json_reader), plain
# CSV tables of text fields (csv_table) and of numbers (numeric_table), atomic files, the option
# error every Check() throws (option_util), content hashes, file locks and output folders. Links
# only nlohmann-json and the standard library, so that avalanche/, which links no image code,
# shares the readers and the messages of the rest.
fringe_library(util
  SOURCES
    atomic_file.cc
    csv_table.cc
    file_lock.cc
    json_reader.cc
    numeric_table.cc
    option_util.cc
    output_folder.cc
  LINKS
    nlohmann_json::nlohmann_json)
