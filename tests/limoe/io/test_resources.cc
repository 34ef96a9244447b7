// The configs/ locator: search order (environment, working folder, source tree, installed share)
// checked against hand-written paths, first-match lookup in scratch folders, and error messages.
#include <ATen/core/Tensor.h>  // before Catch: c10's CHECK macro must not replace Catch's

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "limoe/data/label_map.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/resources.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace fs = std::filesystem;

namespace {

constexpr const char* kEnv = "LIMOE_TEST_RESOURCE_DIR";

// Sets an environment variable for one scope (restores the old value, or unsets it).
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name)) {
      old_ = old;
      had_ = true;
    }
    setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() { had_ ? setenv(name_, old_.c_str(), 1) : unsetenv(name_); }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  const char* name_;
  std::string old_;
  bool had_ = false;
};

// Changes the working folder for one scope.
class ScopedCwd {
 public:
  explicit ScopedCwd(const fs::path& dir) : old_(fs::current_path()) { fs::current_path(dir); }
  ~ScopedCwd() { fs::current_path(old_); }
  ScopedCwd(const ScopedCwd&) = delete;
  ScopedCwd& operator=(const ScopedCwd&) = delete;

 private:
  fs::path old_;
};

// <prefix>/share/limoe/configs/<sub> for this test binary in <prefix>/<bin folder>.
std::string installed(const std::string& sub) {
  const fs::path configs = fs::canonical("/proc/self/exe").parent_path().parent_path() / "share" / "limoe" / "configs";
  return (sub.empty() ? configs : configs / sub).string();
}

std::vector<std::string> strings(const std::vector<fs::path>& dirs) {
  std::vector<std::string> out;
  for (const auto& d : dirs) out.push_back(d.string());
  return out;
}

}  // namespace

TEST_CASE("resource_dirs: environment, working folder, source tree, installed share, in that order", "[io][resources]") {
  using limoe::io::resource_dirs;
  const std::string src = limoe::test::source_path("configs").string();
  using List = std::vector<std::string>;
  unsetenv(kEnv);
  const List plain{src + "/label_maps", installed("label_maps")};
  CHECK(strings(resource_dirs("label_maps", kEnv)) == plain);
  const List with_cwd{"configs/robustness", src + "/robustness", installed("robustness")};
  CHECK(strings(resource_dirs("robustness", kEnv, true)) == with_cwd);
  {
    const fs::path env = limoe::test::scratch_dir("resources_env");
    ScopedEnv set(kEnv, env.string());
    const List with_env{env.string(), src + "/label_maps", installed("label_maps")};
    CHECK(strings(resource_dirs("label_maps", kEnv)) == with_env);
    // configs/ itself: no trailing separator, so "<dir>/_base_/models" reads as it always did.
    const List configs{env.string(), "configs", src, installed("")};
    CHECK(strings(resource_dirs("", kEnv, true)) == configs);
  }
  {
    ScopedEnv empty(kEnv, "");  // set but empty: ignored
    CHECK(resource_dirs("label_maps", kEnv).size() == 2);
  }
}

TEST_CASE("find_resource_file: first folder wins, then first name; errors name every candidate", "[io][resources]") {
  using limoe::io::find_resource_file;
  const fs::path dir = limoe::test::scratch_dir("resources_find");
  const fs::path a = dir / "a", b = dir / "b";
  limoe::io::write_text_atomically((a / "baseline_x.json").string(), "{}");
  limoe::io::write_text_atomically((b / "x.json").string(), "{}");
  fs::create_directories(a / "y.json");  // a folder is not a file
  limoe::io::write_text_atomically((b / "y.json").string(), "{}");
  // a/x.json is missing, a/baseline_x.json exists: a folder earlier in the order beats a name
  // earlier in the list.
  CHECK(find_resource_file({a, b}, {"x.json", "baseline_x.json"}, "thing") == (a / "baseline_x.json").string());
  CHECK(find_resource_file({b, a}, {"x.json", "baseline_x.json"}, "thing") == (b / "x.json").string());
  CHECK(find_resource_file({a, b}, {"y.json"}, "thing") == (b / "y.json").string());
  CHECK_THROWS_WITH(find_resource_file({a, b}, {"z.json", "baseline_z.json"}, "thing 'z'"),
                    "thing 'z' not found (looked in " + (a / "z.json").string() + ", " +
                        (a / "baseline_z.json").string() + ", " + (b / "z.json").string() + ", " +
                        (b / "baseline_z.json").string() + ")");
}

TEST_CASE("label maps: the environment folder, then the working folder only where asked, then the source tree",
          "[io][resources][label_map]") {
  using limoe::io::find_resource_file;
  using limoe::io::resource_dirs;
  const fs::path dir = limoe::test::scratch_dir("resources_order");
  const fs::path env = dir / "env", work = dir / "work";
  limoe::io::write_text_atomically((env / "semantickitti.json").string(), "{}");
  limoe::io::write_text_atomically((work / "configs" / "label_maps" / "semantickitti.json").string(), "{}");
  const std::string shipped = limoe::test::source_path("configs/label_maps/semantickitti.json").string();
  unsetenv(kEnv);
  {
    ScopedCwd cd(work);
    CHECK(find_resource_file(resource_dirs("label_maps", kEnv), {"semantickitti.json"}, "m") == shipped);
    CHECK(find_resource_file(resource_dirs("label_maps", kEnv, true), {"semantickitti.json"}, "m") ==
          "configs/label_maps/semantickitti.json");
    ScopedEnv set(kEnv, env.string());
    CHECK(find_resource_file(resource_dirs("label_maps", kEnv, true), {"semantickitti.json"}, "m") ==
          (env / "semantickitti.json").string());
  }
  // The real caller: a missing map names the override, the source tree and the installed share.
  ScopedEnv set("LIMOE_LABEL_MAP_DIR", env.string());
  try {
    limoe::data::LabelMap::load("no_such_map");
    FAIL("no exception");
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    CHECK_THAT(msg, Catch::Contains("label map 'no_such_map' not found"));
    CHECK_THAT(msg, Catch::Contains((env / "no_such_map.json").string()));
    CHECK_THAT(msg, Catch::Contains(limoe::test::source_path("configs/label_maps/no_such_map.json").string()));
    CHECK_THAT(msg, Catch::Contains(installed("label_maps") + "/no_such_map.json"));
  }
}
