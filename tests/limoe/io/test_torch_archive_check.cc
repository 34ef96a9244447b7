// check_torch_archive: archives torch::save and our .pth writer make pass; hand-made malformed
// archives (truncated, bad opcode, huge length, memo out of range, bad storages, a directory
// pointing outside the file) give one error naming the file and the problem.
#include <ATen/ATen.h>
#include <caffe2/serialize/inline_container.h>
#include <torch/serialize.h>

#include <cstring>
#include <sstream>

#include "limoe/io/pth/pth_file.h"
#include "limoe/io/pth/torch_archive_check.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace pth = limoe::io::pth;

namespace {

// A zip the way LibTorch writes one: every record under "archive/", then "archive/version".
std::string archive_of(const std::vector<std::pair<std::string, std::string>>& records) {
  std::string out;
  caffe2::serialize::PyTorchStreamWriter writer([&](const void* data, size_t n) -> size_t {
    out.append(static_cast<const char*>(data), n);
    return n;
  });
  for (const auto& [name, bytes] : records) writer.writeRecord(name, bytes.data(), bytes.size());
  writer.writeEndOfFile();
  return out;
}

std::string archive_check_error(const std::string& bytes) {
  try {
    pth::check_torch_archive(bytes.data(), bytes.size(), "bad.ckpt");
  } catch (const pth::PthError& e) {
    return e.what();
  }
  return "no error";
}

// The central directory header of `name` (signature PK\1\2, name at +46).
size_t central_header(const std::string& zip, const std::string& name) {
  for (size_t p = zip.find("PK\x01\x02"); p != std::string::npos; p = zip.find("PK\x01\x02", p + 1))
    if (zip.compare(p + 46, name.size(), name) == 0) return p;
  FAIL("no central header for " << name);
  return 0;
}

void put_u32(std::string& s, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) s[at + i] = static_cast<char>((v >> (8 * i)) & 0xFF);
}

// Protocol 2 pickle bytes: "\x80\x02" + body.
std::string pickle2(const std::string& body) { return std::string("\x80\x02", 2) + body; }

// A pickle of _rebuild_tensor_v2(('storage', torch.FloatStorage, key, 'cpu', numel), 0, (numel,), (1,)).
std::string tensor_pickle(const std::string& key, int numel) {
  std::string s = "ctorch._utils\n_rebuild_tensor_v2\n(";
  s += "(X" + std::string("\x07\x00\x00\x00", 4) + "storage" + "ctorch\nFloatStorage\n";
  s += "X" + std::string(1, static_cast<char>(key.size())) + std::string("\x00\x00\x00", 3) + key;
  s += "X" + std::string("\x03\x00\x00\x00", 4) + "cpu" + "K" + std::string(1, static_cast<char>(numel)) + "tQ";
  s += "K" + std::string(1, '\0') + "K" + std::string(1, static_cast<char>(numel)) + "\x85" + "K\x01\x85" + "\x89";
  s += "ccollections\nOrderedDict\n)Rt" + std::string("R.");
  return pickle2(s);
}

}  // namespace

TEST_CASE("check_torch_archive accepts what torch::save and write_pth produce", "[io][pth][archive_check]") {
  torch::serialize::OutputArchive archive;
  archive.write("step", c10::IValue(int64_t{12}));
  archive.write("config", c10::IValue(std::string("{\"stage\":\"tiny\"}")));
  c10::Dict<std::string, at::Tensor> model;
  model.insert("w", at::arange(6, at::kFloat).reshape({2, 3}));
  model.insert("b", at::ones({2}, at::kHalf));
  archive.write("model", c10::IValue(model));
  archive.write("buffer", at::arange(5, at::kByte), /*is_buffer=*/true);
  std::ostringstream os;
  archive.save_to(os);
  const std::string script = os.str();
  CHECK_NOTHROW(pth::check_torch_archive(script.data(), script.size(), "ok.ckpt"));
  // The same bytes still load in LibTorch (the check changed nothing).
  torch::serialize::InputArchive in;
  in.load_from(script.data(), script.size());
  c10::IValue step;
  in.read("step", step);
  CHECK(step.toInt() == 12);

  const std::string saved = pth::pth_bytes(pth::state_dict_value({{"w", at::arange(4, at::kFloat)}}));
  CHECK_NOTHROW(pth::check_torch_archive(saved.data(), saved.size(), "ok.pth"));
  const std::string hand = archive_of({{"data.pkl", tensor_pickle("0", 3)}, {"data/0", std::string(12, '\0')}});
  CHECK(archive_check_error(hand) == "no error");
}

TEST_CASE("a compressed entry claiming more than deflate can produce is refused before it is inflated",
          "[io][pth][archive_check]") {
  // fuzz_checkpoint found it: code/__torch__.py (deflated, 241 bytes) claiming 3.6 GB made
  // LibTorch allocate 3.6 GB twice before inflating.
  torch::serialize::OutputArchive archive;
  archive.write("step", c10::IValue(int64_t{1}));
  std::ostringstream os;
  archive.save_to(os);
  std::string zip = os.str();
  const size_t h = central_header(zip, "archive/code/__torch__.py");
  CHECK(archive_check_error(zip) == "no error");
  zip[h + 10] = 8;  // deflated, as torch.jit.save writes the code (LibTorch's C++ writer stores it)
  put_u32(zip, h + 24, 3640656288u);
  CHECK_THAT(archive_check_error(zip),
             Catch::StartsWith("bad.ckpt: malformed torch archive: zip entry archive/code/__torch__.py claims "
                               "3640656288 bytes inflated from ") &&
                 Catch::Contains("deflate expands at most 1032 times"));
}

TEST_CASE("malformed torch archives give one error naming the file and the problem", "[io][pth][archive_check]") {
  const std::string good = archive_of({{"data.pkl", tensor_pickle("0", 3)}, {"data/0", std::string(12, '\0')}});
  using Catch::Contains;
  using Catch::StartsWith;
  const auto named = StartsWith("bad.ckpt: malformed torch archive: ");

  SECTION("every truncation") {
    for (size_t n = 0; n < good.size(); ++n) CHECK_THAT(archive_check_error(good.substr(0, n)), named);
    CHECK_THAT(archive_check_error(good.substr(0, good.size() / 2)), Contains("end-of-central-directory"));
    CHECK_THAT(archive_check_error(good.substr(0, 3)), Contains("no zip header"));
  }
  SECTION("an unknown opcode") {
    const std::string e = archive_check_error(archive_of({{"data.pkl", pickle2("\xff.")}}));
    CHECK_THAT(e, named && Contains("data.pkl offset 2") && Contains("unknown opcode"));
  }
  SECTION("a string longer than the pickle (the LibTorch unpickler would allocate it)") {
    // BINUNICODE claiming 2^30 bytes, followed by three.
    const std::string e = archive_check_error(archive_of({{"data.pkl", pickle2(std::string("X\x00\x00\x00\x40", 5) + "abc.")}}));
    CHECK_THAT(e, named && Contains("data.pkl offset 2 (BINUNICODE)") && Contains("string of 1073741824 bytes"));
  }
  SECTION("a memo index never stored") {
    const std::string e = archive_check_error(archive_of({{"data.pkl", pickle2(std::string("K\x01q\x00h\x05.", 7))}}));
    CHECK_THAT(e, named && Contains("(BINGET)") && Contains("memo index 5 was never stored"));
  }
  SECTION("a stack underflow and a missing STOP") {
    CHECK_THAT(archive_check_error(archive_of({{"data.pkl", pickle2("0.")}})), named && Contains("stack underflow"));
    CHECK_THAT(archive_check_error(archive_of({{"data.pkl", pickle2("K\x01")}})), named && Contains("no STOP opcode"));
  }
  SECTION("a storage whose record is missing or too small") {
    CHECK_THAT(archive_check_error(archive_of({{"data.pkl", tensor_pickle("7", 3)}})),
               named && Contains("storage record archive/data/7 is missing"));
    CHECK_THAT(archive_check_error(archive_of({{"data.pkl", tensor_pickle("0", 64)}, {"data/0", std::string(4, '\0')}})),
               named && Contains("archive/data/0 holds 4 bytes but 64 Float elements need 256"));
  }
  SECTION("no data.pkl") {
    CHECK_THAT(archive_check_error(archive_of({{"other", "x"}})), named && Contains("no data.pkl"));
  }
  SECTION("a zip directory or entry pointing outside the file") {
    std::string far = good;
    put_u32(far, far.rfind("PK\x05\x06") + 16, 0x7FFFFFF0);  // central directory offset
    CHECK_THAT(archive_check_error(far), named && Contains("lies outside the file"));
    std::string huge = good;
    const size_t h = central_header(huge, "archive/data.pkl");
    put_u32(huge, h + 20, 0x7FFFFFFF);  // compressed and uncompressed size of data.pkl
    put_u32(huge, h + 24, 0x7FFFFFFF);
    CHECK_THAT(archive_check_error(huge),
               named && Contains("zip entry archive/data.pkl claims 2147483647 bytes") && Contains("truncated"));
    std::string moved = good;
    put_u32(moved, central_header(moved, "archive/data/0") + 42, 0x7FFFFFF0);  // local header offset
    CHECK_THAT(archive_check_error(moved), named && Contains("zip entry archive/data/0: no local header"));
  }
}

TEST_CASE("read_torch_archive gives an OutputArchive's values with tensors that outlive the bytes",
          "[io][pth][archive_check]") {
  const at::Tensor w = at::arange(6, at::kFloat).reshape({2, 3});
  const at::Tensor big = at::arange(3, at::kLong).mul(int64_t{1} << 40);
  pth::TorchArchiveValues values;
  {
    torch::serialize::OutputArchive archive;
    archive.write("step", c10::IValue(int64_t{-7}));
    archive.write("name", c10::IValue(std::string("r\xc3\xa9sum\xc3\xa9")));
    c10::Dict<std::string, at::Tensor> model;
    model.insert("w", w);
    model.insert("b", at::ones({2}, at::kHalf));
    archive.write("model", c10::IValue(model));  // restore_type_tag(dict, 'Dict[str, Tensor]')
    c10::List<at::Tensor> tensors({big, w});
    archive.write("tensors", c10::IValue(tensors));  // build_tensorlist
    archive.write("ints", c10::IValue(c10::List<int64_t>({3, -1})));  // build_intlist
    archive.write("reals", c10::IValue(c10::List<double>({0.5, -2.0})));  // build_doublelist
    archive.write("buffer", at::arange(5, at::kByte), /*is_buffer=*/true);
    std::ostringstream os;
    archive.save_to(os);
    std::string bytes = os.str();
    values = pth::read_torch_archive(bytes.data(), bytes.size(), "values.pt");
    std::fill(bytes.begin(), bytes.end(), '\0');  // the values must not view these bytes
  }
  const pth::PickleValue& root = values.data;
  REQUIRE(root.kind() == pth::PickleKind::kObject);
  const pth::PickleValue& attrs = root.as_object().state;
  REQUIRE(attrs.is_dict());
  CHECK(attrs.find("step")->as_int() == -7);
  CHECK(attrs.find("name")->as_string() == "r\xc3\xa9sum\xc3\xa9");
  const pth::PickleValue& model = *attrs.find("model");
  REQUIRE(model.is_dict());
  REQUIRE(model.entries().size() == 2);
  CHECK(model.entries()[0].first.as_string() == "w");
  CHECK(model.entries()[0].second.as_tensor().equal(w));
  CHECK(model.entries()[1].second.as_tensor().scalar_type() == at::kHalf);
  const pth::PickleValue& tensors = *attrs.find("tensors");
  REQUIRE(tensors.kind() == pth::PickleKind::kList);
  REQUIRE(tensors.items().size() == 2);
  CHECK(tensors.items()[0].as_tensor().equal(big));
  CHECK(tensors.items()[1].as_tensor().equal(w));
  const pth::PickleValue& ints = *attrs.find("ints");
  REQUIRE(ints.kind() == pth::PickleKind::kList);
  CHECK(ints.items()[1].as_int() == -1);
  CHECK(attrs.find("reals")->items()[0].as_double() == 0.5);
  CHECK(attrs.find("buffer")->as_tensor().equal(at::arange(5, at::kByte)));
  CHECK(values.constants.kind() == pth::PickleKind::kTuple);  // constants.pkl: ()
  // A malformed archive gets check_torch_archive's message.
  const std::string junk = archive_of({{"data.pkl", pickle2("\xff.")}});
  CHECK_THROWS_WITH(pth::read_torch_archive(junk.data(), junk.size(), "junk.pt"),
                    Catch::StartsWith("junk.pt: malformed torch archive: data.pkl offset 2"));
}
