#include "util/atomic_file.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

namespace fs = std::filesystem;

using testing::Slurp;
using testing::Spit;
using testing::TempDir;

// Every entry of `dir`, by file name.
std::vector<std::string> Entries(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) {
    names.push_back(entry.path().filename().string());
  }
  return names;
}

// The message of the std::runtime_error `f` throws, or a failure when it throws none.
template <typename F>
std::string ErrorOf(F f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected std::runtime_error";
  return "";
}

TEST(WriteFileAtomic, CreatesFileWithExactBytes) {
  TempDir dir;
  const std::string path = dir.File("a.bin");
  const std::string bytes("a\0b\nc\r\n\xff", 8);
  WriteFileAtomic(path, bytes);
  EXPECT_EQ(Slurp(path), bytes);
  EXPECT_EQ(Entries(dir.path()), std::vector<std::string>{"a.bin"});
}

TEST(WriteFileAtomic, OverwritesExistingFile) {
  TempDir dir;
  const std::string path = dir.File("a.txt");
  Spit(path, "a much longer old content that must not survive as a tail");
  WriteFileAtomic(path, "new");
  EXPECT_EQ(Slurp(path), "new");
  EXPECT_EQ(Entries(dir.path()), std::vector<std::string>{"a.txt"});
}

TEST(WriteFileAtomic, WritesEmptyFile) {
  TempDir dir;
  const std::string path = dir.File("empty");
  WriteFileAtomic(path, "");
  ASSERT_TRUE(fs::exists(path));
  EXPECT_EQ(fs::file_size(path), 0u);
}

TEST(WriteFileAtomic, MissingFolderNamesTheFolder) {
  TempDir dir;
  const std::string folder = dir.File("no_such_folder");
  const std::string path = folder + "/a.txt";
  const std::string message = ErrorOf([&] { WriteFileAtomic(path, "x"); });
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("'" + folder + "'"), std::string::npos) << message;
  EXPECT_NE(message.find("does not exist"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(folder));
}

TEST(WriteAtomically, WriterSeesTemporaryBesideDestinationWhileOldFileStays) {
  TempDir dir;
  const std::string path = dir.File("out.dat");
  Spit(path, "old");
  std::string seen_temporary;
  WriteAtomically(path, [&](const std::string& temporary) {
    seen_temporary = temporary;
    EXPECT_NE(temporary, path);
    EXPECT_EQ(fs::path(temporary).parent_path(), fs::path(path).parent_path());
    EXPECT_NE(temporary.find(".tmp."), std::string::npos) << temporary;
    EXPECT_EQ(Slurp(path), "old");  // the destination is untouched until the rename
    Spit(temporary, "new");
  });
  EXPECT_EQ(Slurp(path), "new");
  EXPECT_FALSE(fs::exists(seen_temporary));
  EXPECT_EQ(Entries(dir.path()), std::vector<std::string>{"out.dat"});
}

TEST(WriteAtomically, SuccessiveTemporariesDiffer) {
  TempDir dir;
  const std::string path = dir.File("out.dat");
  std::string first;
  std::string second;
  WriteAtomically(path, [&](const std::string& t) {
    first = t;
    Spit(t, "1");
  });
  WriteAtomically(path, [&](const std::string& t) {
    second = t;
    Spit(t, "2");
  });
  EXPECT_NE(first, second);
  EXPECT_EQ(Slurp(path), "2");
}

TEST(WriteAtomically, ThrowingWriterLeavesOldFileAndNoTemporary) {
  TempDir dir;
  const std::string path = dir.File("keep.txt");
  Spit(path, "precious");
  const std::string message = ErrorOf([&] {
    WriteAtomically(path, [&](const std::string& temporary) {
      Spit(temporary, "half writ");  // a partial file the failure must clean up
      throw std::runtime_error("writer failed on purpose");
    });
  });
  EXPECT_EQ(message, "writer failed on purpose");  // propagated unchanged
  EXPECT_EQ(Slurp(path), "precious");
  EXPECT_EQ(Entries(dir.path()), std::vector<std::string>{"keep.txt"});
}

TEST(WriteAtomically, ThrowingWriterCreatesNothingWhenNoOldFile) {
  TempDir dir;
  const std::string path = dir.File("new.txt");
  EXPECT_THROW(WriteAtomically(path,
                               [&](const std::string& temporary) {
                                 Spit(temporary, "partial");
                                 throw std::logic_error("any exception type propagates");
                               }),
               std::logic_error);
  EXPECT_TRUE(Entries(dir.path()).empty());
}

TEST(WriteAtomically, MissingFolderFailsBeforeCallingWriter) {
  TempDir dir;
  const std::string folder = dir.File("absent");
  bool called = false;
  const std::string message = ErrorOf(
      [&] { WriteAtomically(folder + "/x.txt", [&](const std::string&) { called = true; }); });
  EXPECT_FALSE(called);
  EXPECT_NE(message.find(folder), std::string::npos) << message;
  EXPECT_NE(message.find("does not exist"), std::string::npos) << message;
}

TEST(WriteAtomically, EmptyPathIsAnError) {
  EXPECT_THROW(WriteAtomically("", [](const std::string&) {}), std::runtime_error);
}

TEST(WriteAtomically, FailedRenameOntoFolderRemovesTemporary) {
  TempDir dir;
  const std::string path = dir.File("occupied");
  fs::create_directories(fs::path(path) / "child");  // a non-empty folder cannot be replaced
  const std::string message =
      ErrorOf([&] { WriteAtomically(path, [&](const std::string& t) { Spit(t, "data"); }); });
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("rename failed"), std::string::npos) << message;
  EXPECT_TRUE(fs::is_directory(path));
  EXPECT_EQ(Entries(dir.path()), std::vector<std::string>{"occupied"});
}

TEST(ReadFileToString, ReadsBinaryContent) {
  TempDir dir;
  const std::string path = dir.File("b.bin");
  std::string bytes;
  for (int i = 0; i < 3 * 256; ++i) bytes.push_back(static_cast<char>(i % 256));
  Spit(path, bytes);
  EXPECT_EQ(ReadFileToString(path), bytes);
}

TEST(ReadFileToString, EmptyFileGivesEmptyString) {
  TempDir dir;
  const std::string path = dir.File("empty");
  Spit(path, "");
  EXPECT_EQ(ReadFileToString(path), "");
}

TEST(ReadFileToString, MissingFileNamesPath) {
  TempDir dir;
  const std::string path = dir.File("missing.txt");
  const std::string message = ErrorOf([&] { ReadFileToString(path); });
  EXPECT_EQ(message.rfind(path, 0), 0u) << message;
  EXPECT_NE(message.find("does not exist"), std::string::npos) << message;
}

TEST(ReadFileToString, FolderIsAnError) {
  TempDir dir;
  const std::string message = ErrorOf([&] { ReadFileToString(dir.path()); });
  EXPECT_EQ(message.rfind(dir.path(), 0), 0u) << message;
  EXPECT_NE(message.find("folder"), std::string::npos) << message;
}

TEST(ReadFileToString, RoundTripsWithWriteFileAtomic) {
  TempDir dir;
  const std::string path = dir.File("r.bin");
  const std::string bytes(100000, '\x7f');
  WriteFileAtomic(path, bytes);
  EXPECT_EQ(ReadFileToString(path), bytes);
}

TEST(TemporaryNames, KeepTheExtensionAndNameTheirHostAndPid) {
  const std::string t = TemporaryPathFor("/a/b/tracks.csv");
  EXPECT_EQ(std::filesystem::path(t).parent_path(), "/a/b");
  EXPECT_EQ(std::filesystem::path(t).extension(), ".csv");
  std::string host;
  long pid = 0;
  ASSERT_TRUE(ParseTemporaryName(std::filesystem::path(t).filename().string(), &host, &pid)) << t;
  EXPECT_EQ(pid, static_cast<long>(::getpid()));
  EXPECT_FALSE(host.empty());
  EXPECT_NE(TemporaryPathFor("/a/b/tracks.csv"), t);  // a new name for every write
  ASSERT_TRUE(ParseTemporaryName("white.tmp.node1.cluster.org.44.0.tiff", &host, &pid));
  EXPECT_EQ(host, "node1.cluster.org");
  EXPECT_EQ(pid, 44);
  EXPECT_TRUE(ParseTemporaryName("x.tmp.h.12.3", &host, &pid));
  EXPECT_EQ(pid, 12);
  for (const char* real : {"tracks.csv", "grains.json", "step.tmp.json", "a.tmp.h.x.3.csv",
                           "a.tmp..12.3.csv", ".fringe.lock"}) {
    EXPECT_FALSE(ParseTemporaryName(real, nullptr, nullptr)) << real;
  }
}

TEST(TemporaryNames, OnlyThoseOfDeadProcessesOfThisHostAreRemoved) {
  TempDir dir;
  std::filesystem::create_directories(dir.File("steps/step_00001"));
  // A pid that has just exited: fork a child and reap it.
  const pid_t child = fork();
  if (child == 0) _exit(0);
  ASSERT_GT(child, 0);
  int status = 0;
  waitpid(child, &status, 0);
  const std::string mine = TemporaryPathFor(dir.File("steps/step_00001/grains.json"));
  std::string host;
  long pid = 0;
  ASSERT_TRUE(ParseTemporaryName(std::filesystem::path(mine).filename().string(), &host, &pid));
  const std::string dead =
      dir.File("steps/step_00001/grains.tmp." + host + "." + std::to_string(child) + ".0.json");
  const std::string elsewhere =
      dir.File("tracks.tmp.another-host." + std::to_string(child) + ".0.csv");
  for (const std::string& f : {mine, dead, elsewhere}) Spit(f, "partial");
  EXPECT_EQ(RemoveStaleTemporaries(dir.path()), 1);
  EXPECT_FALSE(std::filesystem::exists(dead));
  EXPECT_TRUE(std::filesystem::exists(mine));       // this process runs
  EXPECT_TRUE(std::filesystem::exists(elsewhere));  // another host's: not ours to judge
}

TEST(PendingFiles, AppearTogetherOnCommitOrNotAtAll) {
  TempDir dir;
  Spit(dir.File("a.json"), "old");
  {
    PendingFiles p;
    p.AddBytes(dir.File("a.json"), "new a");
    p.AddBytes(dir.File("b.csv"), "new b");
  }  // never committed
  EXPECT_EQ(ReadFileToString(dir.File("a.json")), "old");
  EXPECT_FALSE(std::filesystem::exists(dir.File("b.csv")));
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 1);
  PendingFiles p;
  p.AddBytes(dir.File("a.json"), "new a");
  Spit(p.Add(dir.File("c.txt")), "written by another writer");
  p.Commit();
  EXPECT_EQ(ReadFileToString(dir.File("a.json")), "new a");
  EXPECT_EQ(ReadFileToString(dir.File("c.txt")), "written by another writer");
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()), {}), 2);
}

}  // namespace
}  // namespace fringe
