// A user's program: loads an exported LiMoE model with torch::jit::load and checks its logits
// against reference logits of the native model. Links LibTorch and liblimoe_ops ONLY (no LiMoE
// headers, no model classes), which is what docs/architecture.md section 9 promises.
// Not for: writing the reference (write_fixture.cc).
#include <torch/script.h>
#include <torch/serialize.h>

#include <chrono>
#include <fstream>
#include <iostream>
#include <iterator>
#include <string>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: export_consumer <fixture_dir>  (holds sms.pt, single.pt, reference.pt)\n";
    return 2;
  }
  const std::string dir = argv[1];
  try {
    std::ifstream in(dir + "/reference.pt", std::ios::binary);
    if (!in) throw std::runtime_error(dir + "/reference.pt: cannot open");
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const c10::Dict<c10::IValue, c10::IValue> ref = torch::pickle_load(bytes).toGenericDict();
    auto get = [&](const std::string& key) {
      auto it = ref.find(c10::IValue(key));
      if (it == ref.end()) throw std::runtime_error("reference.pt: no entry " + key);
      return it->value().toTensor();
    };
    int failures = 0;
    for (const std::string model : {"sms", "single"}) {
      torch::jit::ExtraFilesMap extra{{"limoe_metadata.json", ""}};
      torch::jit::Module m = torch::jit::load(dir + "/" + model + ".pt", c10::nullopt, extra);
      m.eval();
      const int64_t classes = m.attr("num_classes").toInt();
      if (extra["limoe_metadata.json"].find("\"num_classes\"") == std::string::npos)
        throw std::runtime_error(model + ".pt: no metadata extra file");
      torch::NoGradGuard no_grad;
      for (int i = 0; ref.contains(c10::IValue("points_" + std::to_string(i))); ++i) {
        const at::Tensor pts = get("points_" + std::to_string(i));
        const at::Tensor want = get(model + "_" + std::to_string(i));
        const auto t0 = std::chrono::steady_clock::now();
        const at::Tensor got = m.forward({pts}).toTensor();
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
        const bool shape_ok = got.sizes() == want.sizes() && got.size(1) == classes;
        const double diff = shape_ok ? (got - want).abs().max().item<double>() : -1;
        const bool ok = shape_ok && diff <= 1e-4;
        std::cout << model << " scan " << i << ": N=" << pts.size(0) << " C=" << classes << " max|diff|=" << diff
                  << " " << ms << " ms " << (ok ? "ok" : "FAIL") << "\n";
        if (!ok) ++failures;
      }
    }
    return failures == 0 ? 0 : 1;
  } catch (const std::exception& e) {
    std::cerr << "export_consumer: " << e.what() << "\n";
    return 1;
  }
}
