// HDF5 C API support shared by the io/ files: owned handles, errors that name the file and the
// call, typed attribute and dataset helpers, and the write-to-temporary-then-rename steps.
// Internal to io/ (namespace detail).
#pragma once
#include <fcntl.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "engine/vec3.hpp"

namespace regimemap::io::detail {

// ---------------------------------------------------------------- HDF5 handles and errors

using CloseFn = herr_t (*)(hid_t);

// Owns one HDF5 identifier and closes it with the matching H5*close on every path.
class Handle {
 public:
  Handle() = default;
  Handle(hid_t id, CloseFn close) : id_(id), close_(close) {}
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)), close_(o.close_) {}
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      close();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
      close_ = o.close_;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { close(); }

  hid_t get() const { return id_; }
  // Closes now; the result matters for files (H5Fclose flushes).
  herr_t close() {
    herr_t status = 0;
    if (id_ >= 0) status = close_(std::exchange(id_, H5I_INVALID_HID));
    return status;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
  CloseFn close_ = nullptr;
};

// The serial HDF5 library is not thread-safe; every call in this file runs under this lock.
inline std::mutex& hdf5_mutex() {
  static std::mutex m;
  return m;
}

// Turns off HDF5's automatic error printing for the scope; errors are reported by exceptions.
class QuietErrors {
 public:
  QuietErrors() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietErrors() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }
  QuietErrors(const QuietErrors&) = delete;
  QuietErrors& operator=(const QuietErrors&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

// The innermost message of the current HDF5 error stack (the root cause), or "".
inline std::string hdf5_error_detail() {
  std::string detail;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* err, void* out) -> herr_t {
        if (n == 0 && err != nullptr && err->desc != nullptr)
          *static_cast<std::string*>(out) = err->desc;
        return 0;
      },
      &detail);
  return detail;
}

// Which file an operation is on, for error messages.
class Context {
 public:
  Context(std::string function, std::string path)
      : function_(std::move(function)), path_(std::move(path)) {}

  const std::string& path() const { return path_; }

  [[noreturn]] void fail(const std::string& message) const {
    throw std::runtime_error(function_ + ": " + path_ + ": " + message);
  }
  [[noreturn]] void fail_call(const char* call, const std::string& what) const {
    const std::string detail = hdf5_error_detail();
    fail(std::string(call) + " failed for " + what + (detail.empty() ? "" : " (" + detail + ")"));
  }
  Handle own(hid_t id, CloseFn close, const char* call, const std::string& what) const {
    if (id < 0) fail_call(call, what);
    return Handle(id, close);
  }
  void check(herr_t status, const char* call, const std::string& what) const {
    if (status < 0) fail_call(call, what);
  }

 private:
  std::string function_, path_;
};

// Path of an open object inside the file, for messages ("/particles/all").
inline std::string object_name(hid_t loc) {
  char buf[256] = {};
  const ssize_t n = H5Iget_name(loc, buf, sizeof buf);
  return n > 0 ? std::string(buf) : std::string("?");
}
inline std::string member(hid_t loc, const std::string& name) {
  std::string base = object_name(loc);
  if (base.empty() || base.back() != '/') base += '/';
  return base + name;
}

// ---------------------------------------------------------------- numeric types

template <class T>
struct Num;
template <>
struct Num<double> {
  static hid_t file() { return H5T_IEEE_F64LE; }
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
};
template <>
struct Num<int> {
  static hid_t file() { return H5T_STD_I32LE; }
  static hid_t mem() { return H5T_NATIVE_INT; }
};
template <>
struct Num<std::int64_t> {
  static hid_t file() { return H5T_STD_I64LE; }
  static hid_t mem() { return H5T_NATIVE_INT64; }
};
template <>
struct Num<std::uint64_t> {
  static hid_t file() { return H5T_STD_U64LE; }
  static hid_t mem() { return H5T_NATIVE_UINT64; }
};

template <>
struct Num<std::uint8_t> {
  static hid_t file() { return H5T_STD_U8LE; }
  static hid_t mem() { return H5T_NATIVE_UINT8; }
};

// ---------------------------------------------------------------- writing helpers

inline Handle make_space(const Context& c, const std::vector<hsize_t>& dims,
                         const std::string& what, bool extendible = false) {
  if (dims.empty()) return c.own(H5Screate(H5S_SCALAR), H5Sclose, "H5Screate", what);
  std::vector<hsize_t> maxdims = dims;
  if (extendible) maxdims[0] = H5S_UNLIMITED;
  return c.own(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims.data()),
               H5Sclose, "H5Screate_simple", what);
}

inline Handle make_group(const Context& c, hid_t loc, const std::string& name,
                         bool track_order = false) {
  const std::string what = member(loc, name);
  Handle gcpl;
  hid_t plist = H5P_DEFAULT;
  if (track_order) {
    gcpl = c.own(H5Pcreate(H5P_GROUP_CREATE), H5Pclose, "H5Pcreate", what);
    c.check(H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
            "H5Pset_link_creation_order", what);
    plist = gcpl.get();
  }
  return c.own(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, plist, H5P_DEFAULT), H5Gclose,
               "H5Gcreate2", what);
}

inline void write_attr(const Context& c, hid_t loc, const std::string& name, hid_t file_type,
                       hid_t mem_type, const std::vector<hsize_t>& dims, const void* buf) {
  const std::string what = "attribute " + name + " of " + object_name(loc);
  Handle space = make_space(c, dims, what);
  Handle attr =
      c.own(H5Acreate2(loc, name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT),
            H5Aclose, "H5Acreate2", what);
  c.check(H5Awrite(attr.get(), mem_type, buf), "H5Awrite", what);
}

template <class T>
void attr_scalar(const Context& c, hid_t loc, const std::string& name, T value) {
  write_attr(c, loc, name, Num<T>::file(), Num<T>::mem(), {}, &value);
}

// Fixed-length, null-padded UTF-8 string type of the given size (at least 1 byte).
inline Handle fixed_string_type(const Context& c, std::size_t size, const std::string& what) {
  Handle type = c.own(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy", what);
  c.check(H5Tset_size(type.get(), std::max<std::size_t>(size, 1)), "H5Tset_size", what);
  c.check(H5Tset_strpad(type.get(), H5T_STR_NULLPAD), "H5Tset_strpad", what);
  c.check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "H5Tset_cset", what);
  return type;
}

// Short strings: fixed length (the H5MD convention).
inline void attr_string(const Context& c, hid_t loc, const std::string& name,
                        const std::string& value) {
  Handle type = fixed_string_type(c, value.size(), "attribute " + name);
  write_attr(c, loc, name, type.get(), type.get(), {}, value.c_str());  // c_str: >= 1 byte
}

inline void attr_string_array(const Context& c, hid_t loc, const std::string& name,
                              const std::vector<std::string>& values) {
  std::size_t size = 1;
  for (const auto& v : values) size = std::max(size, v.size());
  std::vector<char> buf(values.size() * size, '\0');
  for (std::size_t i = 0; i < values.size(); ++i)
    std::copy(values[i].begin(), values[i].end(), buf.begin() + static_cast<long>(i * size));
  Handle type = fixed_string_type(c, size, "attribute " + name);
  write_attr(c, loc, name, type.get(), type.get(), {values.size()}, buf.data());
}

// Long strings (JSON documents): variable length, so size is not bounded by the attribute
// header limit.
inline void attr_vlen_string(const Context& c, hid_t loc, const std::string& name,
                             const std::string& value) {
  const std::string what = "attribute " + name;
  if (value.find('\0') != std::string::npos) c.fail(what + " contains a NUL character");
  Handle type = c.own(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy", what);
  c.check(H5Tset_size(type.get(), H5T_VARIABLE), "H5Tset_size", what);
  c.check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "H5Tset_cset", what);
  const char* p = value.c_str();
  write_attr(c, loc, name, type.get(), type.get(), {}, &p);
}

// A dataset; extendible ones (H5MD time-dependent "[variable]" first dimension) are chunked.
inline void write_dataset(const Context& c, hid_t loc, const std::string& name, hid_t file_type,
                          hid_t mem_type, const std::vector<hsize_t>& dims, const void* buf,
                          bool extendible = false) {
  const std::string what = member(loc, name);
  Handle space = make_space(c, dims, what, extendible);
  Handle dcpl;
  hid_t plist = H5P_DEFAULT;
  if (extendible) {
    dcpl = c.own(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "H5Pcreate", what);
    std::vector<hsize_t> chunk(dims.size());
    for (std::size_t i = 0; i < dims.size(); ++i)
      chunk[i] = std::clamp<hsize_t>(dims[i], 1, i == 0 ? 1 : 65536);
    c.check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), "H5Pset_chunk",
            what);
    plist = dcpl.get();
  }
  Handle ds =
      c.own(H5Dcreate2(loc, name.c_str(), file_type, space.get(), H5P_DEFAULT, plist, H5P_DEFAULT),
            H5Dclose, "H5Dcreate2", what);
  hsize_t count = 1;
  for (hsize_t d : dims) count *= d;
  if (count > 0)
    c.check(H5Dwrite(ds.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf), "H5Dwrite", what);
}

template <class T>
void dataset_scalar(const Context& c, hid_t loc, const std::string& name, T value) {
  write_dataset(c, loc, name, Num<T>::file(), Num<T>::mem(), {}, &value);
}

// One H5MD time-dependent element with a single frame: step [1], time [1], value [1, dims...].
template <class T>
void write_element(const Context& c, hid_t parent, const std::string& name, std::int64_t step,
                   double time, const std::vector<hsize_t>& frame_dims,
                   const std::vector<T>& data) {
  Handle g = make_group(c, parent, name);
  write_dataset(c, g.get(), "step", Num<std::int64_t>::file(), Num<std::int64_t>::mem(), {1}, &step,
                true);
  write_dataset(c, g.get(), "time", Num<double>::file(), Num<double>::mem(), {1}, &time, true);
  std::vector<hsize_t> dims{1};
  dims.insert(dims.end(), frame_dims.begin(), frame_dims.end());
  write_dataset(c, g.get(), "value", Num<T>::file(), Num<T>::mem(), dims, data.data(), true);
}

inline std::vector<double> flatten(const std::vector<engine::Vec3>& v) {
  std::vector<double> out;
  out.reserve(3 * v.size());
  for (const auto& a : v) {
    out.push_back(a.x);
    out.push_back(a.y);
    out.push_back(a.z);
  }
  return out;
}

// ---------------------------------------------------------------- atomic replace

[[noreturn]] inline void fail_errno(const Context& c, const std::string& call,
                                    const std::string& what) {
  c.fail(call + " failed for " + what + " (" + std::strerror(errno) + ")");
}

inline void fsync_file(const Context& c, const std::string& p) {
  const int fd = ::open(p.c_str(), O_RDONLY);
  if (fd < 0) fail_errno(c, "open", p);
  const int rc = ::fsync(fd);
  const int saved = errno;
  ::close(fd);
  errno = saved;
  if (rc != 0 && errno != EINVAL) fail_errno(c, "fsync", p);  // EINVAL: fs without fsync
}

inline void write_text(const Context& c, const std::string& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  if (!out) fail_errno(c, "open", p);
  out << text;
  out.close();
  if (!out) c.fail("writing " + p + " failed");
}

inline std::string dir_of(const std::string& p) {
  const auto slash = p.find_last_of('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : p.substr(0, slash);
}
inline std::string base_of(const std::string& p) {
  const auto slash = p.find_last_of('/');
  return slash == std::string::npos ? p : p.substr(slash + 1);
}

// Removes the temporary files still listed when it goes out of scope (on failure).
struct TempFiles {
  std::vector<std::string> paths;
  ~TempFiles() {
    for (const auto& p : paths) std::remove(p.c_str());
  }
};

// ---------------------------------------------------------------- reading helpers

inline std::string read_string_attr(const Context& c, hid_t loc, const std::string& name) {
  const std::string what = "attribute " + name + " of " + object_name(loc);
  Handle attr = c.own(H5Aopen(loc, name.c_str(), H5P_DEFAULT), H5Aclose, "H5Aopen", what);
  Handle type = c.own(H5Aget_type(attr.get()), H5Tclose, "H5Aget_type", what);
  if (H5Tget_class(type.get()) != H5T_STRING) c.fail(what + " is not a string");
  Handle space = c.own(H5Aget_space(attr.get()), H5Sclose, "H5Aget_space", what);
  if (H5Sget_simple_extent_npoints(space.get()) != 1) c.fail(what + " is not a scalar");
  const htri_t variable = H5Tis_variable_str(type.get());
  c.check(variable, "H5Tis_variable_str", what);
  Handle mem = c.own(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy", what);
  if (variable > 0) {
    c.check(H5Tset_size(mem.get(), H5T_VARIABLE), "H5Tset_size", what);
    c.check(H5Tset_cset(mem.get(), H5Tget_cset(type.get())), "H5Tset_cset", what);
    char* p = nullptr;
    c.check(H5Aread(attr.get(), mem.get(), &p), "H5Aread", what);
    std::string out = p != nullptr ? std::string(p) : std::string();
    if (p != nullptr) H5free_memory(p);
    return out;
  }
  const std::size_t size = H5Tget_size(type.get());
  if (size == 0) c.fail_call("H5Tget_size", what);
  c.check(H5Tset_size(mem.get(), size), "H5Tset_size", what);
  c.check(H5Tset_strpad(mem.get(), H5T_STR_NULLPAD), "H5Tset_strpad", what);
  c.check(H5Tset_cset(mem.get(), H5Tget_cset(type.get())), "H5Tset_cset", what);
  std::string buf(size, '\0');
  c.check(H5Aread(attr.get(), mem.get(), buf.data()), "H5Aread", what);
  return buf.substr(0, buf.find('\0'));
}

inline int read_int_attr(const Context& c, hid_t loc, const std::string& name) {
  const std::string what = "attribute " + name + " of " + object_name(loc);
  Handle attr = c.own(H5Aopen(loc, name.c_str(), H5P_DEFAULT), H5Aclose, "H5Aopen", what);
  Handle space = c.own(H5Aget_space(attr.get()), H5Sclose, "H5Aget_space", what);
  if (H5Sget_simple_extent_npoints(space.get()) != 1) c.fail(what + " is not a scalar");
  int value = 0;
  c.check(H5Aread(attr.get(), H5T_NATIVE_INT, &value), "H5Aread", what);
  return value;
}

inline std::vector<hsize_t> dims_of(const Context& c, hid_t ds, const std::string& what) {
  Handle space = c.own(H5Dget_space(ds), H5Sclose, "H5Dget_space", what);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) c.fail_call("H5Sget_simple_extent_ndims", what);
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0)
    c.check(H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr),
            "H5Sget_simple_extent_dims", what);
  return dims;
}

inline std::vector<double> read_series(const Context& c, hid_t group, const std::string& name) {
  const std::string what = member(group, name);
  Handle ds = c.own(H5Dopen2(group, name.c_str(), H5P_DEFAULT), H5Dclose, "H5Dopen2", what);
  const auto dims = dims_of(c, ds.get(), what);
  if (dims.size() != 1) c.fail(what + " is not one-dimensional");
  std::vector<double> values(dims[0]);
  if (!values.empty())
    c.check(H5Dread(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()),
            "H5Dread", what);
  return values;
}

// Link names of a group, in creation order where the group tracks it, else by name.
inline std::vector<std::string> link_names(const Context& c, hid_t group) {
  const std::string what = object_name(group);
  Handle gcpl = c.own(H5Gget_create_plist(group), H5Pclose, "H5Gget_create_plist", what);
  unsigned order_flags = 0;
  c.check(H5Pget_link_creation_order(gcpl.get(), &order_flags), "H5Pget_link_creation_order", what);
  const H5_index_t index =
      (order_flags & H5P_CRT_ORDER_TRACKED) != 0 ? H5_INDEX_CRT_ORDER : H5_INDEX_NAME;
  H5G_info_t info{};
  c.check(H5Gget_info(group, &info), "H5Gget_info", what);
  std::vector<std::string> names;
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    const ssize_t len =
        H5Lget_name_by_idx(group, ".", index, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
    if (len < 0) c.fail_call("H5Lget_name_by_idx", what);
    std::string name(static_cast<std::size_t>(len) + 1, '\0');
    if (H5Lget_name_by_idx(group, ".", index, H5_ITER_INC, i, name.data(), name.size(),
                           H5P_DEFAULT) < 0)
      c.fail_call("H5Lget_name_by_idx", what);
    name.resize(static_cast<std::size_t>(len));
    names.push_back(std::move(name));
  }
  return names;
}

// Opens path read-only with close degree STRONG: objects the library itself left open on an
// error path (a damaged file) are closed with the file.
inline Handle open_for_reading(const Context& c, const std::string& path) {
  Handle fapl = c.own(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "H5Pcreate", "file access list");
  c.check(H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG), "H5Pset_fclose_degree", path);
  return c.own(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get()), H5Fclose, "H5Fopen", path);
}

// A dataset of any rank as a flat vector; dims gets its shape.
template <class T>
std::vector<T> read_dataset(const Context& c, hid_t loc, const std::string& name,
                            std::vector<hsize_t>& dims) {
  const std::string what = member(loc, name);
  Handle ds = c.own(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose, "H5Dopen2", what);
  dims = dims_of(c, ds.get(), what);
  hsize_t count = 1;
  for (hsize_t d : dims) count *= d;
  if (count > (hsize_t(1) << 33)) c.fail(what + " is too large");
  std::vector<T> values(count);
  if (count > 0)
    c.check(H5Dread(ds.get(), Num<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()),
            "H5Dread", what);
  return values;
}

template <class T>
T read_scalar_attr(const Context& c, hid_t loc, const std::string& name) {
  const std::string what = "attribute " + name + " of " + object_name(loc);
  Handle attr = c.own(H5Aopen(loc, name.c_str(), H5P_DEFAULT), H5Aclose, "H5Aopen", what);
  Handle space = c.own(H5Aget_space(attr.get()), H5Sclose, "H5Aget_space", what);
  if (H5Sget_simple_extent_npoints(space.get()) != 1) c.fail(what + " is not a scalar");
  T value{};
  c.check(H5Aread(attr.get(), Num<T>::mem(), &value), "H5Aread", what);
  return value;
}

// Writes the file at path through path + ".tmp": write(tmp) makes it, then it is fsynced and
// renamed into place (a crash never leaves a half-written file under the final name).
template <class Write>
void replace_file(const Context& c, const std::string& path, Write write) {
  const std::string tmp = path + ".tmp";
  struct Remove {
    std::string p;
    ~Remove() {
      if (!p.empty()) std::remove(p.c_str());
    }
  } guard{tmp};
  write(tmp);
  fsync_file(c, tmp);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) fail_errno(c, "rename", tmp);
  guard.p.clear();
  const int dir_fd = ::open(dir_of(path).c_str(), O_RDONLY | O_DIRECTORY);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
}

}  // namespace regimemap::io::detail
