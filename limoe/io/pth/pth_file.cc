// read_pth / write_pth: the torch.save zip container (through LibTorch's PyTorchStreamReader /
// Writer), storages as CPU tensors, the state-dict and metadata helpers, and atomic writes.
#include "limoe/io/pth/pth_file.h"

#include <ATen/ops/empty.h>
#include <c10/util/Exception.h>
#include <caffe2/serialize/inline_container.h>
#include <caffe2/serialize/read_adapter_interface.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <unordered_map>
#include <unordered_set>

#include "limoe/io/pth/pickler.h"
#include "limoe/io/pth/zip_directory.h"

namespace limoe::io::pth {

namespace {

std::string first_line(const std::string& s) {
  const auto nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

// The message of a c10::Error without its backtrace or source location.
std::string c10_message(const c10::Error& e) { return first_line(e.what_without_backtrace()); }

std::string errno_text(int err) { return std::strerror(err); }

// --- inputs for PyTorchStreamReader: never read outside [0, size) ---

class FileInput final : public caffe2::serialize::ReadAdapterInterface {
 public:
  FileInput(int fd, size_t size) : fd_(fd), size_(size) {}
  ~FileInput() override { ::close(fd_); }
  size_t size() const override { return size_; }
  size_t read(uint64_t pos, void* buf, size_t n, const char*) const override {
    if (pos >= size_) return 0;
    n = std::min<uint64_t>(n, size_ - pos);
    size_t done = 0;
    while (done < n) {
      const ssize_t r = ::pread(fd_, static_cast<char*>(buf) + done, n - done, static_cast<off_t>(pos + done));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) break;  // a short count makes the reader report the failure
      done += static_cast<size_t>(r);
    }
    return done;
  }

 private:
  int fd_;
  size_t size_;
};

// --- the file's first bytes ---

void check_magic(const uint8_t* head, size_t n, const std::string& name) {
  if (n == 0) throw PthError(name + ": empty file (0 bytes), not a PyTorch checkpoint");
  if (n >= 4 && head[0] == 'P' && head[1] == 'K' && (head[2] == 3 || head[2] == 5) && (head[3] == 4 || head[3] == 6))
    return;
  // Legacy torch.save (torch < 1.6 or _use_new_zipfile_serialization=False): a pickle of the
  // magic number 0x1950a86a20f9469cfc6c, then more pickles and raw storages.
  static const uint8_t kLegacy[] = {0x80, 0x02, 0x8a, 0x0a, 0x6c, 0xfc, 0x9c, 0x46, 0xf9, 0x20, 0x6a, 0xa8, 0x50, 0x19};
  if (n >= sizeof kLegacy && std::memcmp(head, kLegacy, sizeof kLegacy) == 0)
    throw PthError(name + ": legacy torch.save format (torch < 1.6 or _use_new_zipfile_serialization=False) is not "
                   "supported; re-save it with torch >= 1.6: torch.save(torch.load(f), 'new.pth')");
  if (n > 262 && std::memcmp(head + 257, "ustar", 5) == 0)
    throw PthError(name + ": legacy tar torch.save format (torch < 0.4) is not supported; re-save it with torch >= 1.6");
  if (head[0] == 0x80)
    throw PthError(name + ": a bare pickle, not a torch.save zip archive; re-save it with torch >= 1.6 torch.save");
  throw PthError(name + ": not a PyTorch checkpoint (no zip header; expected a torch.save file)");
}

// --- the reader proper ---

PthFile read_archive(std::shared_ptr<caffe2::serialize::ReadAdapterInterface> in, const std::string& name,
                     const PthReadOptions& options) {
  {
    uint8_t head[300] = {};
    const size_t n = in->read(0, head, std::min<size_t>(sizeof head, in->size()));
    check_magic(head, n, name);
  }
  std::vector<ZipEntry> entries;
  std::unordered_map<std::string, uint64_t> sizes;  // full entry name -> uncompressed bytes
  // A directory that cannot be understood is left to miniz, whose own error is then reported.
  if (list_zip_entries(*in, options.max_records, entries).empty()) {
    for (const auto& e : entries) {
      if (e.uncompressed > options.max_record_bytes)
        throw PthError(name + ": zip entry " + e.name + " holds " + std::to_string(e.uncompressed) +
                       " bytes, more than the limit of " + std::to_string(options.max_record_bytes));
      if (e.method == 0 && e.uncompressed > in->size())
        throw PthError(name + ": zip entry " + e.name + " claims " + std::to_string(e.uncompressed) +
                       " bytes but the file has " + std::to_string(in->size()) + " (truncated or corrupt)");
      sizes[e.name] = e.uncompressed;
    }
  }

  PthFile file;
  file.path = name;
  std::unique_ptr<caffe2::serialize::PyTorchStreamReader> reader;
  try {
    reader = std::make_unique<caffe2::serialize::PyTorchStreamReader>(in);
    file.format_version = static_cast<int64_t>(reader->version());
    file.records = reader->getAllRecords();
  } catch (const c10::Error& e) {
    throw PthError(name + ": not a readable torch.save zip archive: " + c10_message(e));
  }
  if (file.records.size() > options.max_records)
    throw PthError(name + ": more than " + std::to_string(options.max_records) + " zip entries");
  if (!entries.empty()) {
    const std::string& first = entries.front().name;
    file.archive_name = first.substr(0, first.find('/'));
  }
  auto record = [&](const std::string& rec, const char* what) -> std::tuple<at::DataPtr, size_t> {
    try {
      return reader->getRecord(rec);
    } catch (const c10::Error& e) {
      throw PthError(name + ": cannot read " + what + " " + rec + ": " + c10_message(e));
    }
  };
  // TorchScript archives (torch.jit.save) hold a data.pkl too, of __torch__ objects: refuse them
  // here rather than hand back a tree without a state dict.
  bool torchscript = reader->hasRecord("constants.pkl");
  for (const auto& r : file.records) torchscript = torchscript || r.rfind("code/", 0) == 0;
  if (torchscript)
    throw PthError(name + ": a TorchScript archive (torch.jit.save), not a torch.save checkpoint; load it with "
                   "torch::jit::load");
  if (!reader->hasRecord("data.pkl")) throw PthError(name + ": no data.pkl in the archive (not a torch.save checkpoint)");
  if (reader->hasRecord("byteorder")) {
    auto [ptr, n] = record("byteorder", "record");
    const std::string order(static_cast<const char*>(ptr.get()), n);
    if (order.rfind("little", 0) != 0)
      throw PthError(name + ": storages are stored '" + order + "'-endian; only little-endian files are supported");
  }
  const std::string pickle_entry = file.archive_name + "/data.pkl";
  if (sizes.count(pickle_entry) && sizes[pickle_entry] > options.max_pickle_bytes)
    throw PthError(name + ": data.pkl holds " + std::to_string(sizes[pickle_entry]) + " bytes, more than the limit of " +
                   std::to_string(options.max_pickle_bytes));
  auto [pkl, pkl_size] = record("data.pkl", "the pickle");
  if (pkl_size > options.max_pickle_bytes)
    throw PthError(name + ": data.pkl is larger than the limit of " + std::to_string(options.max_pickle_bytes) + " bytes");

  std::unordered_map<std::string, PickleValue> loaded;  // storage key -> 1-D tensor over it
  auto load_storage = [&](const PickleValue& pid) -> PickleValue {
    const StorageId id = parse_storage_id(pid);
    auto it = loaded.find(id.key);
    if (it != loaded.end()) {
      storage_tensor(id, it->second.as_tensor().storage(), "data/" + id.key, it->second.as_tensor());
      return it->second;
    }
    const std::string rec = "data/" + id.key;
    if (!reader->hasRecord(rec)) throw PthError("storage record " + rec + " is missing from the archive");
    auto [ptr, n] = record(rec, "storage");
    c10::Storage storage(c10::Storage::use_byte_size_t(), n, std::move(ptr), nullptr, false);
    PickleValue v = PickleValue::tensor(storage_tensor(id, storage, rec));
    loaded.emplace(id.key, v);
    return v;
  };
  try {
    file.root = unpickle(static_cast<const uint8_t*>(pkl.get()), pkl_size, load_storage, options.limits);
  } catch (const PthError& e) {
    throw PthError(name + ": data.pkl " + e.what());
  }
  file.storages = loaded.size();
  return file;
}

// --- writing ---

// A file descriptor for the temporary file; removes the file unless committed.
struct TempFile {
  std::string path;
  int fd = -1;
  bool committed = false;
  ~TempFile() {
    if (fd >= 0) ::close(fd);
    if (!committed && !path.empty()) ::unlink(path.c_str());
  }
};

void write_archive(const PickleValue& root, const std::function<void(const void*, size_t)>& sink) {
  std::vector<StorageRef> storages;
  const std::string pkl = pickle_for_torch(root, storages);
  try {
    caffe2::serialize::PyTorchStreamWriter writer([&](const void* data, size_t n) -> size_t {
      sink(data, n);
      return n;  // failures are recorded by the sink; the writer must not throw midway
    });
    writer.writeRecord("data.pkl", pkl.data(), pkl.size());
    static const char kNothing = 0;
    for (const auto& s : storages) {
      const void* data = s.storage.nbytes() ? s.storage.data() : &kNothing;
      writer.writeRecord("data/" + s.key, data, s.storage.nbytes());
    }
    writer.writeEndOfFile();
  } catch (const c10::Error& e) {
    throw PthError("zip writer: " + c10_message(e));
  }
}

}  // namespace

PthFile read_pth(const std::string& path, const PthReadOptions& options) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    throw PthError(path + (err == ENOENT ? ": checkpoint not found" : ": cannot open checkpoint: " + errno_text(err)));
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw PthError(path + ": not a regular file");
  }
  auto in = std::make_shared<FileInput>(fd, static_cast<size_t>(st.st_size));
  return read_archive(in, path, options);
}

PthFile read_pth_bytes(const void* data, size_t size, const std::string& name, const PthReadOptions& options) {
  return read_archive(std::make_shared<MemoryZipInput>(data, size), name, options);
}

StateDict find_state_dict(const PickleValue& root, const std::string& name) {
  const PickleValue* sd = nullptr;
  std::string where;
  if (root.is_dict()) {
    for (const char* key : {"state_dict", "model"}) {
      const PickleValue* v = root.find(key);
      if (v && v->is_dict()) {
        sd = v;
        where = std::string("['") + key + "']";
        break;
      }
    }
    if (!sd && !root.entries().empty()) {
      bool all_tensors = true;
      for (const auto& [k, v] : root.entries()) all_tensors = all_tensors && v.is_tensor();
      if (all_tensors) sd = &root;
    }
  }
  if (!sd)
    throw PthError(name + ": no state dict: expected a dict with 'state_dict' or 'model', or a dict of tensors; the "
                   "file holds " + root.describe());
  StateDict out;
  out.reserve(sd->entries().size());
  for (const auto& [k, v] : sd->entries()) {
    if (!k.is_string()) throw PthError(name + ": state dict" + where + " has a key that is " + k.describe());
    if (!v.is_tensor())
      throw PthError(name + ": state dict" + where + " entry '" + k.as_string() + "' is " + v.describe() +
                     ", not a tensor");
    out.emplace_back(k.as_string(), v.as_tensor());
  }
  return out;
}

StateDict strip_prefix(const StateDict& state, const std::string& prefix) {
  StateDict out;
  out.reserve(state.size());
  std::unordered_set<std::string> seen;
  for (const auto& [k, t] : state) {
    std::string key = (!prefix.empty() && k.rfind(prefix, 0) == 0) ? k.substr(prefix.size()) : k;
    if (!seen.insert(key).second)
      throw PthError("stripping '" + prefix + "' makes two state dict keys '" + key + "'");
    out.emplace_back(std::move(key), t);
  }
  return out;
}

const PickleValue* find_path(const PickleValue& root, const std::string& dotted) {
  const PickleValue* cur = &root;
  size_t start = 0;
  while (cur) {
    const size_t dot = dotted.find('.', start);
    const std::string key = dotted.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    const PickleValue* holder = cur;
    if (cur->kind() == PickleKind::kObject) holder = &cur->as_object().state;
    cur = holder->find(key);
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  return cur;
}

std::vector<std::string> dataset_classes(const PickleValue& root) {
  std::vector<std::string> out;
  const PickleValue* classes = find_path(root, "meta.dataset_meta.classes");
  if (!classes) return out;
  if (!classes->is_sequence()) throw PthError("meta.dataset_meta.classes is " + classes->describe() + ", not a list");
  for (const auto& c : classes->items()) {
    if (!c.is_string()) throw PthError("meta.dataset_meta.classes holds " + c.describe());
    out.push_back(c.as_string());
  }
  return out;
}

namespace {

// numpy dtype object -> ATen dtype; the descriptor string is its first constructor argument and
// the byte order the second field of its BUILD state.
at::ScalarType numpy_dtype(const PickleValue& d) {
  if (d.kind() != PickleKind::kObject || d.name() != "dtype")
    throw PthError("numpy value has a dtype of " + d.describe());
  const auto& o = d.as_object();
  if (o.args.kind() != PickleKind::kTuple || o.args.items().empty() || !o.args.items()[0].is_string())
    throw PthError("numpy dtype without a descriptor");
  const std::string& code = o.args.items()[0].as_string();
  if (o.state.kind() == PickleKind::kTuple && o.state.items().size() > 1 && o.state.items()[1].is_string() &&
      o.state.items()[1].as_string() == ">")
    throw PthError("big-endian numpy arrays are not supported");
  static const std::pair<const char*, at::ScalarType> kCodes[] = {
      {"f2", at::kHalf}, {"f4", at::kFloat}, {"f8", at::kDouble}, {"i1", at::kChar}, {"i2", at::kShort},
      {"i4", at::kInt},  {"i8", at::kLong},  {"u1", at::kByte},   {"b1", at::kBool}, {"c8", at::kComplexFloat},
      {"c16", at::kComplexDouble}};
  for (const auto& [c, t] : kCodes)
    if (code == c) return t;
  throw PthError("numpy dtype '" + code + "' has no ATen equivalent");
}

bool is_numpy_module(const std::string& m) {
  return m == "numpy.core.multiarray" || m == "numpy._core.multiarray" || m == "numpy.core.numeric" ||
         m == "numpy._core.numeric";
}

at::Tensor tensor_from_bytes(const std::string& raw, at::ScalarType dtype, const std::vector<int64_t>& shape, bool fortran) {
  __int128 count = 1;
  for (int64_t s : shape) {
    if (s < 0) throw PthError("numpy array has a negative size");
    count *= s;
    if (count > (__int128{1} << 40)) throw PthError("numpy array is too large");
  }
  const size_t need = static_cast<size_t>(count) * c10::elementSize(dtype);
  if (raw.size() != need)
    throw PthError("numpy array holds " + std::to_string(raw.size()) + " bytes, its shape needs " + std::to_string(need));
  std::vector<int64_t> dims = shape;
  if (fortran) std::reverse(dims.begin(), dims.end());
  at::Tensor t = at::empty(dims, at::TensorOptions().dtype(dtype));
  if (need) std::memcpy(t.data_ptr(), raw.data(), need);
  if (fortran && dims.size() > 1) {
    std::vector<int64_t> perm(dims.size());
    for (size_t i = 0; i < perm.size(); ++i) perm[i] = static_cast<int64_t>(perm.size() - 1 - i);
    t = t.permute(perm).contiguous();
  }
  return t;
}

}  // namespace

std::optional<at::Tensor> numpy_to_tensor(const PickleValue& v) {
  if (v.kind() != PickleKind::kObject || !is_numpy_module(v.module())) return std::nullopt;
  const auto& o = v.as_object();
  if (v.name() == "scalar") {
    if (o.args.kind() != PickleKind::kTuple || o.args.items().size() != 2 || o.args.items()[1].kind() != PickleKind::kBytes)
      throw PthError("numpy scalar with arguments " + o.args.describe());
    return tensor_from_bytes(o.args.items()[1].as_bytes(), numpy_dtype(o.args.items()[0]), {}, false);
  }
  if (v.name() == "_frombuffer") {
    // Protocol 5: _frombuffer(buffer, dtype, shape, order) with the buffer pickled in band.
    const auto& a = o.args;
    if (a.kind() != PickleKind::kTuple || a.items().size() != 4 || a.items()[0].kind() != PickleKind::kBytes ||
        !a.items()[2].is_sequence())
      throw PthError("numpy _frombuffer with arguments " + a.describe());
    std::vector<int64_t> shape;
    for (const auto& d : a.items()[2].items()) shape.push_back(d.as_int());
    const bool fortran = a.items()[3].is_string() && a.items()[3].as_string() == "F";
    return tensor_from_bytes(a.items()[0].as_bytes(), numpy_dtype(a.items()[1]), shape, fortran);
  }
  if (v.name() == "_reconstruct") {
    // BUILD state: (version, shape, dtype, is_fortran, raw bytes).
    const auto& s = o.state;
    if (s.kind() != PickleKind::kTuple || s.items().size() != 5) throw PthError("numpy array with state " + s.describe());
    const auto& f = s.items();
    std::vector<int64_t> shape;
    if (!f[1].is_sequence()) throw PthError("numpy array shape is " + f[1].describe());
    for (const auto& d : f[1].items()) shape.push_back(d.as_int());
    if (f[4].kind() != PickleKind::kBytes) throw PthError("numpy array data is " + f[4].describe() + " (object arrays are not supported)");
    return tensor_from_bytes(f[4].as_bytes(), numpy_dtype(f[2]), shape, f[3].kind() == PickleKind::kBool && f[3].as_bool());
  }
  return std::nullopt;
}

PickleValue state_dict_value(const StateDict& state) {
  PickleValue d = PickleValue::dict(true);
  for (const auto& [k, t] : state) d.set_item(PickleValue::string(k), PickleValue::tensor(t));
  return d;
}

std::string pth_bytes(const PickleValue& root) {
  std::string out;
  write_archive(root, [&](const void* data, size_t n) { out.append(static_cast<const char*>(data), n); });
  return out;
}

void write_pth_value(const std::string& path, const PickleValue& root) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  if (target.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(target.parent_path(), ec);
    if (ec) throw PthError(path + ": cannot create the folder: " + ec.message());
  }
  TempFile tmp;
  tmp.path = path + ".tmp." + std::to_string(::getpid());
  tmp.fd = ::open(tmp.path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (tmp.fd < 0) {
    const int err = errno;
    tmp.path.clear();  // nothing was created
    throw PthError(path + ": cannot create the temporary file beside it: " + errno_text(err));
  }
  int write_errno = 0;
  try {
    write_archive(root, [&](const void* data, size_t n) {
      const char* p = static_cast<const char*>(data);
      while (n > 0 && write_errno == 0) {
        const ssize_t w = ::write(tmp.fd, p, n);
        if (w < 0 && errno == EINTR) continue;
        if (w <= 0) {
          write_errno = w < 0 ? errno : EIO;
          break;
        }
        p += w;
        n -= static_cast<size_t>(w);
      }
    });
  } catch (const PthError& e) {
    throw PthError(path + ": " + e.what());
  }
  if (write_errno) throw PthError(path + ": write failed: " + errno_text(write_errno));
  if (::fsync(tmp.fd) != 0) throw PthError(path + ": write failed (fsync): " + errno_text(errno));
  const int fd = tmp.fd;
  tmp.fd = -1;
  if (::close(fd) != 0) throw PthError(path + ": write failed (close): " + errno_text(errno));
  if (::rename(tmp.path.c_str(), path.c_str()) != 0)
    throw PthError(path + ": cannot rename the temporary file over it: " + errno_text(errno));
  tmp.committed = true;
}

void write_pth(const std::string& path, const StateDict& state,
               const std::vector<std::pair<std::string, PickleValue>>& extra) {
  PickleValue root = PickleValue::dict(false);
  root.set_item(PickleValue::string("state_dict"), state_dict_value(state));
  for (const auto& [k, v] : extra) {
    if (k == "state_dict") throw PthError(path + ": an extra entry may not be called 'state_dict'");
    root.set_item(PickleValue::string(k), v);
  }
  write_pth_value(path, root);
}

void write_pth_state_dict(const std::string& path, const StateDict& state) {
  write_pth_value(path, state_dict_value(state));
}

}  // namespace limoe::io::pth
