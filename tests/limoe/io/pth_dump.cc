// pth_dump: a test helper that prints what the C++ .pth reader sees, in a form
// tests/python/test_pth_io.py prints from torch.load too, and writes files for Python to read.
// Not for: users (limoe_train convert is the tool); the output format serves the test only.
//
//   pth_dump dump FILE            every value, tensor checksum and storage sharing, line by line
//   pth_dump copy IN OUT          read IN, write the whole tree to OUT
//   pth_dump write OUT            a fixed state dict + meta ({'state_dict', 'meta'})
//   pth_dump write-varied OUT     the same with every dtype and non-contiguous / shared tensors
//   pth_dump write-bare OUT       the fixed state dict alone (an OrderedDict)
//   pth_dump check FILE           "ok" or the error on stderr and exit 1
//   pth_dump torture FILE         every truncation and many byte flips in memory: only PthError
#include <ATen/ATen.h>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <sstream>

#include "limoe/io/pth/pth_file.h"
#include "limoe/io/pth/pth_fuzz.h"

namespace pth = limoe::io::pth;

namespace {

std::string dtype_name(at::ScalarType t) {
  switch (t) {
    case at::kFloat: return "float32";
    case at::kDouble: return "float64";
    case at::kHalf: return "float16";
    case at::kBFloat16: return "bfloat16";
    case at::kLong: return "int64";
    case at::kInt: return "int32";
    case at::kShort: return "int16";
    case at::kChar: return "int8";
    case at::kByte: return "uint8";
    case at::kBool: return "bool";
    case at::kComplexFloat: return "complex64";
    case at::kComplexDouble: return "complex128";
    default: return c10::toString(t);
  }
}

std::string escape(const std::string& s) {
  std::string out;
  char buf[8];
  for (unsigned char c : s) {
    if (c >= 0x21 && c <= 0x7e && c != '\\') {
      out += static_cast<char>(c);
    } else {
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  return out;
}

uint64_t checksum_bytes(const uint8_t* p, size_t n) {
  uint64_t h = 0;
  for (size_t i = 0; i < n; ++i) h += static_cast<uint64_t>(p[i]) * (static_cast<uint64_t>(i) * 2654435761ull + 1);
  return h;
}

uint64_t checksum(const at::Tensor& t) {
  at::Tensor c = t.contiguous();
  return checksum_bytes(static_cast<const uint8_t*>(c.data_ptr()), static_cast<size_t>(c.nbytes()));
}

std::string dims(at::IntArrayRef d) {
  std::string s = "[";
  for (size_t i = 0; i < d.size(); ++i) s += (i ? "," : "") + std::to_string(d[i]);
  return s + "]";
}

std::string key_text(const pth::PickleValue& k) {
  if (k.is_string()) return escape(k.as_string());
  if (k.kind() == pth::PickleKind::kInt) return "#" + std::to_string(k.as_int());
  return "?";
}

class Dumper {
 public:
  void walk(const pth::PickleValue& v, const std::string& path) {
    using K = pth::PickleKind;
    char buf[64];
    switch (v.kind()) {
      case K::kNone: line("none", path, ""); return;
      case K::kBool: line("bool", path, v.as_bool() ? "True" : "False"); return;
      case K::kInt: line("int", path, std::to_string(v.as_int())); return;
      case K::kBigInt: line("bigint", path, std::to_string(v.as_bytes().size())); return;
      case K::kFloat:
        std::snprintf(buf, sizeof buf, "%.17g", v.as_double());
        line("float", path, buf);
        return;
      case K::kString: line("str", path, escape(v.as_string())); return;
      case K::kBytes: {
        const auto& b = v.as_bytes();
        line("bytes", path, std::to_string(b.size()) + " " +
                                std::to_string(checksum_bytes(reinterpret_cast<const uint8_t*>(b.data()), b.size())));
        return;
      }
      case K::kTensor: {
        const at::Tensor& t = v.as_tensor();
        auto [it, fresh] = shares_.emplace(t.storage().unsafeGetStorageImpl(), shares_.size());
        line("tensor", path, dtype_name(t.scalar_type()) + " " + dims(t.sizes()) + " " + dims(t.strides()) + " " +
                                 std::to_string(t.storage_offset()) + " share" + std::to_string(it->second) + " " +
                                 std::to_string(checksum(t)));
        return;
      }
      case K::kList:
      case K::kTuple:
      case K::kSet: {
        line(v.kind() == K::kList ? "list" : v.kind() == K::kTuple ? "tuple" : "set", path, std::to_string(v.items().size()));
        for (size_t i = 0; i < v.items().size(); ++i) walk(v.items()[i], path + "/[" + std::to_string(i) + "]");
        return;
      }
      case K::kDict: {
        line(v.ordered() ? "odict" : "dict", path, std::to_string(v.entries().size()));
        for (const auto& [k, e] : v.entries()) walk(e, path + "/" + key_text(k));
        const auto& attrs = v.dict_attributes();
        if (attrs.is_dict())
          for (const auto& [k, e] : attrs.entries()) walk(e, path + "/@" + key_text(k));
        return;
      }
      case K::kGlobal: line("global", path, v.qualified_name()); return;
      case K::kObject: {
        if (auto t = pth::numpy_to_tensor(v)) {
          line("numpy", path, dtype_name(t->scalar_type()) + " " + dims(t->sizes()) + " " + std::to_string(checksum(*t)));
          return;
        }
        line("object", path, v.qualified_name());
        const auto& state = v.as_object().state;
        if (state.is_dict())
          for (const auto& [k, e] : state.entries()) walk(e, path + "/." + key_text(k));
        return;
      }
    }
  }

 private:
  void line(const char* kind, const std::string& path, const std::string& rest) {
    std::cout << kind << " " << (path.empty() ? "/" : path) << (rest.empty() ? "" : " ") << rest << "\n";
  }
  std::map<const c10::StorageImpl*, size_t> shares_;
};

pth::StateDict fixed_state_dict() {
  pth::StateDict sd;
  sd.emplace_back("lin.weight", at::arange(12, at::kFloat).reshape({4, 3}) * 0.25 - 1.0);
  sd.emplace_back("lin.bias", at::arange(4, at::kFloat) * 0.5);
  sd.emplace_back("bn.weight", at::ones({4}));
  sd.emplace_back("bn.bias", at::zeros({4}));
  sd.emplace_back("bn.running_mean", at::arange(4, at::kFloat) * 0.125);
  sd.emplace_back("bn.running_var", at::ones({4}) * 2);
  sd.emplace_back("bn.num_batches_tracked", at::scalar_tensor(7, at::kLong));
  return sd;
}

pth::StateDict varied_state_dict() {
  pth::StateDict sd = fixed_state_dict();
  sd.emplace_back("half", at::arange(6, at::kFloat).to(at::kHalf).reshape({2, 3}));
  sd.emplace_back("bf16", at::arange(5, at::kFloat).to(at::kBFloat16) * 0.5);
  sd.emplace_back("long", at::arange(-3, 3, at::kLong));
  sd.emplace_back("bool", at::arange(4, at::kLong).remainder(2).eq(0));
  sd.emplace_back("int8", at::arange(-4, 4, at::kLong).to(at::kChar));
  sd.emplace_back("double", at::arange(3, at::kDouble) / 8);
  sd.emplace_back("transposed", at::arange(6, at::kFloat).reshape({2, 3}).t());
  sd.emplace_back("offset", at::arange(10, at::kFloat).slice(0, 3, 8));
  at::Tensor base = at::arange(8, at::kFloat);
  sd.emplace_back("shared_a", base.view({2, 4}));
  sd.emplace_back("shared_b", base.slice(0, 2, 6));
  sd.emplace_back("empty", at::zeros({0, 3}));
  sd.emplace_back("scalar", at::scalar_tensor(3.5));
  return sd;
}

std::vector<std::pair<std::string, pth::PickleValue>> fixed_meta() {
  using V = pth::PickleValue;
  V meta = V::dict();
  meta.set_item(V::string("epoch"), V::integer(3));
  meta.set_item(V::string("lr"), V::real(0.001));
  meta.set_item(V::string("name"), V::string("limoe \xe2\x9c\x93"));
  meta.set_item(V::string("flag"), V::boolean(true));
  meta.set_item(V::string("none"), V::none());
  meta.set_item(V::string("neg"), V::integer(-123456789012));
  meta.set_item(V::string("blob"), V::bytes(std::string("\x00\x01\xff\x80z", 5)));
  V dataset_meta = V::dict();
  dataset_meta.set_item(V::string("classes"), V::tuple({V::string("car"), V::string("pedestrian")}));
  meta.set_item(V::string("dataset_meta"), dataset_meta);
  V nested = V::dict();
  nested.set_item(V::string("a"), V::list({V::integer(1), V::integer(2), V::integer(300000)}));
  nested.set_item(V::integer(5), V::tuple({V::real(-0.5)}));
  meta.set_item(V::string("nested"), nested);
  return {{"meta", meta}};
}

int usage() {
  std::cerr << "usage: pth_dump dump|copy|write|write-varied|write-bare|check|torture ARGS\n";
  return 2;
}

int torture(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  size_t ok = 0, errors = 0;
  auto attempt = [&](const std::string& b, const std::string& what) {
    try {
      pth::PthFile f = pth::read_pth_bytes(b.data(), b.size(), "cut.pth");
      ++ok;
      pth::fuzz_pth_bytes(reinterpret_cast<const uint8_t*>(b.data()), b.size());
    } catch (const pth::PthError& e) {
      const std::string m = e.what();
      if (m.rfind("cut.pth: ", 0) != 0 || m.find("Exception raised from") != std::string::npos ||
          m.find('\n') != std::string::npos) {
        std::cerr << what << ": badly formed message: " << m << "\n";
        std::exit(1);
      }
      ++errors;
    }
  };
  for (size_t n = 0; n < bytes.size(); ++n) attempt(bytes.substr(0, n), "cut " + std::to_string(n));
  std::mt19937 rng(1234);
  for (int i = 0; i < 3000; ++i) {
    std::string b = bytes;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) b[rng() % b.size()] = static_cast<char>(rng() & 0xFF);
    attempt(b, "flip " + std::to_string(i));
  }
  std::cout << "torture " << bytes.size() << " cuts+flips ok=" << ok << " errors=" << errors << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) return usage();
  const std::string cmd = argv[1];
  try {
    if (cmd == "dump") {
      pth::PthFile f = pth::read_pth(argv[2]);
      std::cout << "archive " << f.archive_name << "\n";
      std::cout << "storages " << f.storages << "\n";
      Dumper().walk(f.root, "");
      try {
        for (const auto& [k, t] : pth::find_state_dict(f.root, argv[2]))
          std::cout << "sd " << escape(k) << " " << dtype_name(t.scalar_type()) << " " << dims(t.sizes()) << "\n";
        for (const auto& [k, t] : pth::strip_prefix(pth::find_state_dict(f.root, argv[2])))
          std::cout << "sdstrip " << escape(k) << "\n";
      } catch (const pth::PthError& e) {
        std::cout << "nosd\n";
      }
      std::string classes;
      for (const auto& c : pth::dataset_classes(f.root)) classes += (classes.empty() ? "" : ",") + c;
      std::cout << "classes " << classes << "\n";
      return 0;
    }
    if (cmd == "copy" && argc == 4) {
      pth::write_pth_value(argv[3], pth::read_pth(argv[2]).root);
      return 0;
    }
    if (cmd == "write") {
      pth::write_pth(argv[2], fixed_state_dict(), fixed_meta());
      return 0;
    }
    if (cmd == "write-varied") {
      pth::write_pth(argv[2], varied_state_dict(), fixed_meta());
      return 0;
    }
    if (cmd == "write-bare") {
      pth::write_pth_state_dict(argv[2], fixed_state_dict());
      return 0;
    }
    if (cmd == "check") {
      pth::PthFile f = pth::read_pth(argv[2]);
      std::cout << "ok " << f.root.describe() << "\n";
      return 0;
    }
    if (cmd == "torture") return torture(argv[2]);
  } catch (const pth::PthError& e) {
    std::cerr << e.what() << "\n";
    return 1;
  }
  return usage();
}
