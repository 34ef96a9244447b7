// .pth interop: the pickle VM on hand-written opcodes, limits and errors, the C++ write/read round
// trip, truncations and byte flips, atomic writes. The Python side is tests/python/test_pth_io.py.
#include <ATen/ATen.h>
#include <sys/resource.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <random>

#include "limoe/io/pth/pth_file.h"
#include "limoe/io/pth/pth_fuzz.h"
#include "limoe/io/pth/unpickler.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace pth = limoe::io::pth;
using std::string_literals::operator""s;
using pth::PickleKind;
using pth::PickleValue;

namespace {

PickleValue run(const std::string& bytes, const pth::PickleLimits& limits = {}) {
  auto no_storage = [](const PickleValue&) -> PickleValue { throw pth::PthError("no storages here"); };
  return pth::unpickle(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), no_storage, limits);
}

std::string error_of(const std::string& bytes, const pth::PickleLimits& limits = {}) {
  try {
    run(bytes, limits);
  } catch (const pth::PthError& e) {
    return e.what();
  }
  return "no error";
}

std::string bytes_of(std::initializer_list<int> b) {
  std::string s;
  for (int c : b) s += static_cast<char>(c);
  return s;
}

pth::StateDict sample_state() {
  pth::StateDict sd;
  at::Tensor base = at::arange(24, at::kFloat);
  sd.emplace_back("conv.weight", at::arange(12, at::kFloat).reshape({2, 2, 3}) - 5);
  sd.emplace_back("conv.bias", at::arange(2, at::kDouble));
  sd.emplace_back("half", at::arange(6, at::kFloat).to(at::kHalf));
  sd.emplace_back("bf16", (at::arange(4, at::kFloat) * 0.5).to(at::kBFloat16));
  sd.emplace_back("count", at::scalar_tensor(42, at::kLong));
  sd.emplace_back("mask", at::arange(5, at::kLong).remainder(2).eq(1));
  sd.emplace_back("t", base.view({4, 6}).t());
  sd.emplace_back("tail", base.slice(0, 20, 24));
  sd.emplace_back("empty", at::zeros({0, 4}, at::kInt));
  return sd;
}

}  // namespace

TEST_CASE("pickle VM: binary opcodes of protocols 2-4", "[io][pth]") {
  // {'a': [1, -2, 70000, 2**70, 1.5, None, True, 'é', b'\x00\xff'], 'b': ('x',), 5: frozenset()}
  std::string p = bytes_of({0x80, 4, 0x95}) + std::string(8, '\0');
  p += "}";                                      // EMPTY_DICT
  p += bytes_of({0x94});                         // MEMOIZE -> 0
  p += "(" + bytes_of({0x8c, 1}) + "a";          // MARK SHORT_BINUNICODE 'a'
  p += "]" + bytes_of({0x94}) + "(";             // EMPTY_LIST MEMOIZE MARK
  p += "K" + bytes_of({1});                      // 1
  p += "J" + bytes_of({0xfe, 0xff, 0xff, 0xff});  // -2
  p += "J" + bytes_of({0x70, 0x11, 0x01, 0x00});  // 70000
  p += bytes_of({0x8a, 9, 0, 0, 0, 0, 0, 0, 0, 0, 0x40});  // LONG1 2**70
  p += "G" + bytes_of({0x3f, 0xf8, 0, 0, 0, 0, 0, 0});     // 1.5
  p += "N" + bytes_of({0x88});
  p += "X" + bytes_of({2, 0, 0, 0, 0xc3, 0xa9});
  p += "C" + bytes_of({2, 0x00, 0xff});
  p += "e";                                      // APPENDS
  p += bytes_of({0x8c, 1}) + "b" + bytes_of({0x8c, 1}) + "x" + bytes_of({0x85});  // 'b': ('x',)
  p += "K" + bytes_of({5}) + "(" + bytes_of({0x91});  // 5: frozenset()
  p += "u.";                                     // SETITEMS STOP
  PickleValue v = run(p);
  REQUIRE(v.is_dict());
  REQUIRE(v.entries().size() == 3);
  const auto& a = v.find("a")->items();
  REQUIRE(a.size() == 9);
  CHECK(a[0].as_int() == 1);
  CHECK(a[1].as_int() == -2);
  CHECK(a[2].as_int() == 70000);
  CHECK(a[3].kind() == PickleKind::kBigInt);
  CHECK(a[4].as_double() == 1.5);
  CHECK(a[5].is_none());
  CHECK(a[6].as_bool());
  CHECK(a[7].as_string() == "\xc3\xa9");
  CHECK(a[8].as_bytes() == std::string("\x00\xff", 2));
  CHECK(v.find("b")->items()[0].as_string() == "x");
  CHECK(v.entries()[2].first.as_int() == 5);
  CHECK(v.entries()[2].second.frozen());
}

TEST_CASE("pickle VM: memo, DUP, globals, REDUCE, NEWOBJ and BUILD", "[io][pth]") {
  // OrderedDict([('k', 1)]) via REDUCE; a placeholder via NEWOBJ + BUILD; _codecs.encode bytes;
  // the memo returns the same node.
  std::string p = bytes_of({0x80, 2}) + "(";
  p += "ccollections\nOrderedDict\n]q\x01(X\x01\x00\x00\x00kK\x01\x86" "e\x85R"s;
  p += "cmy.mod\nThing\n)\x81}(X\x01\x00\x00\x00sK\x07ub"s;
  p += "c_codecs\nencode\nX\x02\x00\x00\x00\xc3\xbfX\x06\x00\x00\x00latin1\x86R"s;
  p += "h\x01" "2";  // BINGET 1 (the list), DUP
  p += "c__builtin__\nset\n]K\x03" "a\x85R"s;
  p += "t.";
  PickleValue v = run(p);
  REQUIRE(v.kind() == PickleKind::kTuple);
  const auto& t = v.items();
  REQUIRE(t.size() == 6);
  CHECK(t[0].ordered());
  CHECK(t[0].find("k")->as_int() == 1);
  CHECK(t[1].kind() == PickleKind::kObject);
  CHECK(t[1].qualified_name() == "my.mod.Thing");
  CHECK(t[1].as_object().ctor == pth::ObjectCtor::kNewObj);
  CHECK(t[1].as_object().state.find("s")->as_int() == 7);
  CHECK(t[2].as_bytes() == "\xff");
  CHECK(t[3].node() == t[4].node());
  CHECK(t[3].kind() == PickleKind::kList);
  CHECK(t[5].kind() == PickleKind::kSet);
  CHECK(t[5].items()[0].as_int() == 3);
}

TEST_CASE("pickle VM: protocol 0 text opcodes", "[io][pth]") {
  const std::string p =
      "(dp0\nS'name'\np1\nS'it\\'s\\x41'\np2\nsVcaf\\u00e9\np3\n(lp4\nI12\naI01\naL-5L\naF0.25\nag1\nasI-7\n(tp5\ns.";
  PickleValue v = run(p);
  REQUIRE(v.is_dict());
  CHECK(v.find("name")->as_string() == "it'sA");
  const auto& l = v.find("caf\xc3\xa9")->items();
  REQUIRE(l.size() == 5);
  CHECK(l[0].as_int() == 12);
  CHECK(l[1].as_bool());
  CHECK(l[2].as_int() == -5);
  CHECK(l[3].as_double() == 0.25);
  CHECK(l[4].as_string() == "name");
  CHECK(v.entries()[2].first.as_int() == -7);
}

TEST_CASE("pickle VM: malformed input gives one clear error", "[io][pth]") {
  CHECK_THAT(error_of(""), Catch::Contains("no STOP"));
  CHECK_THAT(error_of("\x80\x02K"), Catch::Contains("truncated"));
  CHECK_THAT(error_of("\x80\x06N."), Catch::Contains("unsupported pickle protocol 6"));
  CHECK_THAT(error_of("\x80\x02\xff"), Catch::Contains("unknown opcode 0xff"));
  CHECK_THAT(error_of("\x80\x02h\x05."s), Catch::Contains("memo index 5"));
  CHECK_THAT(error_of("\x80\x02."), Catch::Contains("stack underflow"));
  CHECK_THAT(error_of("\x80\x02Na."), Catch::Contains("APPEND"));
  CHECK_THAT(error_of("\x80\x02Ne."), Catch::Contains("no MARK"));
  CHECK_THAT(error_of("\x80\x02X\xff\xff\xff\x7f"s), Catch::Contains("truncated"));
  CHECK_THAT(error_of("\x80\x02X\x01\x00\x00\x00k)R."s), Catch::Contains("not a global"));
  CHECK_THAT(error_of("\x80\x02]q\x00h\x00" "a."s), Catch::Contains("contains itself"));
  CHECK_THAT(error_of("\x80\x02NQ."), Catch::Contains("no storages here"));
  CHECK_THAT(error_of("\x80\x02\x97."), Catch::Contains("out-of-band"));
  // Offsets and opcode names are in the message.
  CHECK_THAT(error_of("\x80\x02h\x05."s), Catch::Contains("offset 2 (BINGET)"));
  // Nesting beyond the limit: 300 lists in lists.
  std::string deep = "\x80\x02";
  for (int i = 0; i < 300; ++i) deep += "]";
  for (int i = 0; i < 299; ++i) deep += "a";
  deep += ".";
  CHECK_THAT(error_of(deep), Catch::Contains("nesting deeper than 200"));
  pth::PickleLimits small;
  small.max_memo = 2;
  CHECK_THAT(error_of("\x80\x02Nq\x00q\x01q\x02."s, small), Catch::Contains("memo entries"));
  small.max_stack = 3;
  CHECK_THAT(error_of("\x80\x02NNNN.", small), Catch::Contains("stack deeper"));
  // A million nested lists neither overflows the C++ stack nor leaks (the VM breaks them up).
  std::string huge = "\x80\x02";
  huge += std::string(1000000, ']') + std::string(999999, 'a') + ".";
  CHECK_THAT(error_of(huge), Catch::Contains("nesting deeper"));
}

TEST_CASE("pickle VM: a long key fetched from the memo many times stays fast", "[io][pth]") {
  // 200k SETITEMs of one 200 kB key: hashing it each time would take minutes.
  std::string p = "\x80\x02}"s;
  const uint32_t n = 200000;
  p += "X" + std::string(reinterpret_cast<const char*>(&n), 4) + std::string(n, 'k') + "q\x00Ns"s;
  for (int i = 0; i < 200000; ++i) p += "h\x00Ns"s;
  p += ".";
  PickleValue v = run(p);
  CHECK(v.entries().size() == 200001);  // too long to be merged: kept as they come
  CHECK(v.find(std::string(n, 'k')) != nullptr);
  // Short duplicate keys are merged like Python's dict: the first place, the last value.
  PickleValue d = run("\x80\x02}(X\x01\x00\x00\x00" "aK\x01X\x01\x00\x00\x00" "bK\x02X\x01\x00\x00\x00" "aK\x03u."s);
  REQUIRE(d.entries().size() == 2);
  CHECK(d.entries()[0].first.as_string() == "a");
  CHECK(d.entries()[0].second.as_int() == 3);
}

TEST_CASE("view_storage checks every element lies inside the storage", "[io][pth]") {
  at::Tensor st = at::arange(10, at::kFloat);
  CHECK(pth::view_storage(st, 2, {2, 3}, {3, 1}).equal(st.slice(0, 2, 8).view({2, 3})));
  CHECK(pth::view_storage(st, 9, {1}, {1}).item<float>() == 9);
  CHECK(pth::view_storage(st, 10, {0, 5}, {5, 1}).numel() == 0);
  CHECK_THROWS_WITH(pth::view_storage(st, 5, {2, 3}, {3, 1}), Catch::Contains("storage holds 10"));
  CHECK_THROWS_WITH(pth::view_storage(st, -1, {1}, {1}), Catch::Contains("negative"));
  CHECK_THROWS_WITH(pth::view_storage(st, 0, {2}, {-1}), Catch::Contains("negative"));
  CHECK_THROWS_WITH(pth::view_storage(st, 0, {2}, {1, 1}), Catch::Contains("strides"));
  CHECK_THROWS_WITH(pth::view_storage(st, 0, {int64_t{1} << 40, int64_t{1} << 40}, {0, 0}), Catch::Contains("too many"));
  // A stride-0 view passed as "storage" is checked against the real storage.
  at::Tensor wide = st.slice(0, 0, 1).expand({100});
  CHECK_THROWS_WITH(pth::view_storage(wide, 50, {1}, {1}), Catch::Contains("storage holds 10"));
}

TEST_CASE("C++ write then read keeps keys, order, dtypes, strides, values and sharing", "[io][pth]") {
  const pth::StateDict sd = sample_state();
  PickleValue root = PickleValue::dict();
  root.set_item(PickleValue::string("state_dict"), pth::state_dict_value(sd));
  PickleValue meta = PickleValue::dict();
  PickleValue dm = PickleValue::dict();
  dm.set_item(PickleValue::string("classes"), PickleValue::list({PickleValue::string("car"), PickleValue::string("tree")}));
  meta.set_item(PickleValue::string("dataset_meta"), dm);
  meta.set_item(PickleValue::string("big"), PickleValue::integer(int64_t{1} << 40));
  meta.set_item(PickleValue::string("blob"), PickleValue::bytes(std::string("\x00\x80\xff", 3)));
  meta.set_item(PickleValue::string("set"), PickleValue::set({PickleValue::integer(1)}));
  root.set_item(PickleValue::string("meta"), meta);
  const std::string bytes = pth::pth_bytes(root);
  pth::PthFile f = pth::read_pth_bytes(bytes.data(), bytes.size(), "mem.pth");
  CHECK(f.archive_name == "archive");
  CHECK(f.format_version >= 3);
  CHECK(f.storages == 8);  // t and tail share one
  const pth::StateDict back = pth::find_state_dict(f.root, "mem.pth");
  REQUIRE(back.size() == sd.size());
  for (size_t i = 0; i < sd.size(); ++i) {
    INFO(sd[i].first);
    CHECK(back[i].first == sd[i].first);
    CHECK(back[i].second.scalar_type() == sd[i].second.scalar_type());
    CHECK(back[i].second.sizes() == sd[i].second.sizes());
    CHECK(back[i].second.strides() == sd[i].second.strides());
    CHECK(back[i].second.storage_offset() == sd[i].second.storage_offset());
    CHECK(back[i].second.equal(sd[i].second));
  }
  CHECK(back[6].second.storage().unsafeGetStorageImpl() == back[7].second.storage().unsafeGetStorageImpl());
  CHECK(pth::dataset_classes(f.root) == std::vector<std::string>{"car", "tree"});
  CHECK(pth::find_path(f.root, "meta.big")->as_int() == int64_t{1} << 40);
  CHECK(pth::find_path(f.root, "meta.blob")->as_bytes() == std::string("\x00\x80\xff", 3));
  CHECK(pth::find_path(f.root, "meta.set")->kind() == PickleKind::kSet);
  CHECK(pth::find_path(f.root, "meta.missing") == nullptr);
  // Reading what was written and writing it again gives the same bytes.
  CHECK(pth::pth_bytes(f.root) == bytes);
}

TEST_CASE("find_state_dict: state_dict, model, bare dict, prefixes, errors", "[io][pth]") {
  auto sd = pth::state_dict_value({{"module.a", at::ones({1})}, {"module.b", at::zeros({2})}});
  PickleValue with_model = PickleValue::dict();
  with_model.set_item(PickleValue::string("meta"), PickleValue::dict());
  with_model.set_item(PickleValue::string("model"), sd);
  CHECK(pth::find_state_dict(with_model).size() == 2);
  CHECK(pth::find_state_dict(sd)[1].first == "module.b");
  auto stripped = pth::strip_prefix(pth::find_state_dict(sd));
  CHECK(stripped[0].first == "a");
  CHECK(stripped[1].first == "b");
  CHECK_THROWS_WITH(pth::strip_prefix({{"module.a", at::ones({1})}, {"a", at::ones({1})}}), Catch::Contains("two state dict keys 'a'"));
  PickleValue bad = PickleValue::dict();
  PickleValue inner = PickleValue::dict(true);
  inner.set_item(PickleValue::string("w"), PickleValue::string("oops"));
  bad.set_item(PickleValue::string("state_dict"), inner);
  CHECK_THROWS_WITH(pth::find_state_dict(bad, "x.pth"), Catch::Contains("x.pth") && Catch::Contains("'w'"));
  CHECK_THROWS_WITH(pth::find_state_dict(PickleValue::list(), "y.pth"), Catch::Contains("y.pth: no state dict"));
}

TEST_CASE("numpy placeholders decode to tensors", "[io][pth]") {
  // numpy.dtype('f4') with BUILD state (3, '<', ...); an ndarray (2, 3) float32; a scalar int64.
  auto dtype = [](const char* code) {
    PickleValue d = PickleValue::object("numpy", "dtype", pth::ObjectCtor::kReduce,
                                        PickleValue::tuple({PickleValue::string(code), PickleValue::boolean(false),
                                                            PickleValue::boolean(true)}));
    d.mutable_object().state = PickleValue::tuple({PickleValue::integer(3), PickleValue::string("<")});
    return d;
  };
  at::Tensor ref = at::arange(6, at::kFloat).reshape({2, 3});
  PickleValue arr = PickleValue::object("numpy.core.multiarray", "_reconstruct", pth::ObjectCtor::kReduce, PickleValue::tuple());
  arr.mutable_object().state = PickleValue::tuple(
      {PickleValue::integer(1), PickleValue::tuple({PickleValue::integer(2), PickleValue::integer(3)}), dtype("f4"),
       PickleValue::boolean(false), PickleValue::bytes(std::string(static_cast<const char*>(ref.data_ptr()), 24))});
  auto t = pth::numpy_to_tensor(arr);
  REQUIRE(t);
  CHECK(t->equal(ref));
  int64_t seven = 7;
  PickleValue scalar = PickleValue::object(
      "numpy.core.multiarray", "scalar", pth::ObjectCtor::kReduce,
      PickleValue::tuple({dtype("i8"), PickleValue::bytes(std::string(reinterpret_cast<const char*>(&seven), 8))}));
  CHECK(pth::numpy_to_tensor(scalar)->item<int64_t>() == 7);
  CHECK_FALSE(pth::numpy_to_tensor(PickleValue::integer(1)));
  PickleValue u16 = PickleValue::object("numpy.core.multiarray", "scalar", pth::ObjectCtor::kReduce,
                                        PickleValue::tuple({dtype("u2"), PickleValue::bytes("ab")}));
  CHECK_THROWS_WITH(pth::numpy_to_tensor(u16), Catch::Contains("'u2'"));
}

TEST_CASE("every truncation and random byte flips of a .pth give PthError naming the file", "[io][pth]") {
  pth::StateDict sd = {{"w", at::arange(6, at::kFloat).reshape({2, 3})}, {"b", at::ones({2}, at::kHalf)}};
  const std::string bytes = pth::pth_bytes(pth::state_dict_value(sd));
  size_t errors = 0;
  auto attempt = [&](const std::string& b) {
    try {
      pth::read_pth_bytes(b.data(), b.size(), "cut.pth");
    } catch (const pth::PthError& e) {
      const std::string m = e.what();
      if (m.rfind("cut.pth: ", 0) != 0 || m.find("Exception raised") != std::string::npos) FAIL(m);
      ++errors;
    }
  };
  for (size_t n = 0; n < bytes.size(); ++n) attempt(bytes.substr(0, n));
  CHECK(errors == bytes.size());  // no cut of a zip reads (the directory is at the end)
  std::mt19937 rng(7);
  for (int i = 0; i < 2000; ++i) {
    std::string b = bytes;
    b[rng() % b.size()] = static_cast<char>(rng() & 0xFF);
    attempt(b);
    limoe::io::pth::fuzz_pth_bytes(reinterpret_cast<const uint8_t*>(b.data()), b.size());
  }
  for (int i = 0; i < 500; ++i) {
    std::string b(rng() % 600, '\0');
    for (auto& c : b) c = static_cast<char>(rng() & 0xFF);
    if (i % 2) b.replace(0, std::min<size_t>(4, b.size()), "PK\x03\x04", std::min<size_t>(4, b.size()));
    CHECK(limoe::io::pth::fuzz_pth_bytes(reinterpret_cast<const uint8_t*>(b.data()), b.size()) == 0);
  }
}

TEST_CASE("read_pth errors name the file: missing, empty, not a zip, legacy, folder", "[io][pth]") {
  auto dir = limoe::test::scratch_dir("pth_errors");
  auto put = [&](const std::string& name, const std::string& content) {
    std::ofstream((dir / name).string(), std::ios::binary) << content;
    return (dir / name).string();
  };
  const std::string missing = (dir / "missing.pth").string();
  CHECK_THROWS_WITH(pth::read_pth(missing), Catch::Contains(missing + ": checkpoint not found"));
  const std::string empty = put("empty.pth", "");
  CHECK_THROWS_WITH(pth::read_pth(empty), Catch::Contains(empty + ": empty file"));
  const std::string text = put("text.pth", "hello, world\n");
  CHECK_THROWS_WITH(pth::read_pth(text), Catch::Contains(text + ": not a PyTorch checkpoint"));
  const std::string legacy = put("legacy.pth", bytes_of({0x80, 0x02, 0x8a, 0x0a, 0x6c, 0xfc, 0x9c, 0x46, 0xf9, 0x20, 0x6a,
                                                          0xa8, 0x50, 0x19, 0x2e}));
  CHECK_THROWS_WITH(pth::read_pth(legacy), Catch::Contains("legacy") && Catch::Contains("torch >= 1.6"));
  const std::string fake_zip = put("fake.pth", "PK\x03\x04 not really a zip at all, just text");
  CHECK_THROWS_WITH(pth::read_pth(fake_zip), Catch::Contains(fake_zip + ": not a readable torch.save zip archive"));
  CHECK_THROWS_WITH(pth::read_pth(dir.string()), Catch::Contains("not a regular file"));
  // A zip whose storage record is too small for the tensor.
  std::string good = pth::pth_bytes(pth::state_dict_value({{"w", at::ones({4})}}));
  pth::PthFile ok = pth::read_pth_bytes(good.data(), good.size(), "ok.pth");
  CHECK(pth::find_state_dict(ok.root).at(0).second.equal(at::ones({4})));
}

TEST_CASE("write_pth is atomic: failures leave no temporary file and name the cause", "[io][pth]") {
  auto dir = limoe::test::scratch_dir("pth_write");
  const std::string path = (dir / "out.pth").string();
  pth::write_pth(path, sample_state());
  const auto first = std::filesystem::file_size(path);
  CHECK(pth::find_state_dict(pth::read_pth(path).root).size() == sample_state().size());
  auto count_files = [&] {
    int n = 0;
    for (auto& e : std::filesystem::directory_iterator(dir)) n += e.is_regular_file();
    return n;
  };
  // A value the writer cannot pickle: the old file stays, no temp file is left.
  pth::StateDict cyclic = sample_state();
  PickleValue l = PickleValue::list();
  l.append(l);
  CHECK_THROWS_WITH(pth::write_pth(path, cyclic, {{"loop", l}}), Catch::Contains(path) && Catch::Contains("contains itself"));
  l.shared_node()->clear_children();  // break the cycle so the list is freed
  CHECK(count_files() == 1);
  CHECK(std::filesystem::file_size(path) == first);
  // A write error (file-size limit: EFBIG, the same path as ENOSPC) names the cause.
  struct rlimit old {};
  getrlimit(RLIMIT_FSIZE, &old);
  auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  struct rlimit tiny = old;
  tiny.rlim_cur = 1000;
  setrlimit(RLIMIT_FSIZE, &tiny);
  std::string message;
  try {
    pth::write_pth((dir / "big.pth").string(), {{"w", at::zeros({10000})}});
  } catch (const pth::PthError& e) {
    message = e.what();
  }
  setrlimit(RLIMIT_FSIZE, &old);
  std::signal(SIGXFSZ, old_handler);
  CHECK_THAT(message, Catch::Contains("big.pth: write failed: File too large"));
  CHECK(count_files() == 1);
  // A folder that cannot be created.
  CHECK_THROWS_WITH(pth::write_pth(path + "/sub/x.pth", sample_state()), Catch::Contains("cannot create the folder"));
  // The bare variant round-trips to the same OrderedDict.
  pth::write_pth_state_dict((dir / "bare.pth").string(), sample_state());
  auto bare = pth::read_pth((dir / "bare.pth").string());
  CHECK(bare.root.ordered());
  CHECK(pth::find_state_dict(bare.root).size() == sample_state().size());
}
