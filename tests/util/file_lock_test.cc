// File locks: a lock excludes a conflicting holder (flock locks belong to the open file, so two
// locks in one process conflict as two processes would), shared holders coexist, and the lock
// file goes with its last holder.
#include "util/file_lock.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "tests/testing/test_util.h"

namespace fringe {
namespace {

TEST(FileLock, ExclusiveExcludesAndSharedCoexist) {
  testing::TempDir tmp;
  const std::string path = tmp.File("run.lock");
  {
    FileLock a = FileLock::Wait(path, FileLock::Mode::kExclusive);
    ASSERT_TRUE(a.held());
    EXPECT_FALSE(FileLock::Try(path, FileLock::Mode::kExclusive).held());
    EXPECT_FALSE(FileLock::Try(path, FileLock::Mode::kShared).held());
  }
  FileLock s1 = FileLock::Try(path, FileLock::Mode::kShared);
  FileLock s2 = FileLock::Try(path, FileLock::Mode::kShared);
  EXPECT_TRUE(s1.held());
  EXPECT_TRUE(s2.held());
  EXPECT_FALSE(FileLock::Try(path, FileLock::Mode::kExclusive).held());
}

TEST(FileLock, TheLockFileGoesWithItsLastHolder) {
  testing::TempDir tmp;
  const std::string path = tmp.File("step.lock");
  FileLock a = FileLock::Wait(path, FileLock::Mode::kShared);
  FileLock b = FileLock::Wait(path, FileLock::Mode::kShared);
  a.Release();
  EXPECT_TRUE(std::filesystem::exists(path)) << "b still holds it";
  b.Release();
  EXPECT_FALSE(std::filesystem::exists(path));
  // A moved-from lock holds nothing and releases nothing.
  FileLock c = FileLock::Wait(path, FileLock::Mode::kExclusive);
  FileLock d = std::move(c);
  EXPECT_FALSE(c.held());
  EXPECT_TRUE(d.held());
}

TEST(FileLock, AnUnopenablePathIsAnErrorNamingIt) {
  try {
    FileLock::Wait("/proc/no/such/folder/x.lock", FileLock::Mode::kExclusive);
    FAIL() << "no throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/proc/no/such/folder/x.lock"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace fringe
