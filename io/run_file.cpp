#include "io/run_file.hpp"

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
#include <utility>

namespace regimemap::io {
namespace {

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
std::mutex& hdf5_mutex() {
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
std::string hdf5_error_detail() {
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
std::string object_name(hid_t loc) {
  char buf[256] = {};
  const ssize_t n = H5Iget_name(loc, buf, sizeof buf);
  return n > 0 ? std::string(buf) : std::string("?");
}
std::string member(hid_t loc, const std::string& name) {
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

// ---------------------------------------------------------------- writing helpers

Handle make_space(const Context& c, const std::vector<hsize_t>& dims, const std::string& what,
                  bool extendible = false) {
  if (dims.empty()) return c.own(H5Screate(H5S_SCALAR), H5Sclose, "H5Screate", what);
  std::vector<hsize_t> maxdims = dims;
  if (extendible) maxdims[0] = H5S_UNLIMITED;
  return c.own(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims.data()),
               H5Sclose, "H5Screate_simple", what);
}

Handle make_group(const Context& c, hid_t loc, const std::string& name, bool track_order = false) {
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

void write_attr(const Context& c, hid_t loc, const std::string& name, hid_t file_type,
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
Handle fixed_string_type(const Context& c, std::size_t size, const std::string& what) {
  Handle type = c.own(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy", what);
  c.check(H5Tset_size(type.get(), std::max<std::size_t>(size, 1)), "H5Tset_size", what);
  c.check(H5Tset_strpad(type.get(), H5T_STR_NULLPAD), "H5Tset_strpad", what);
  c.check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "H5Tset_cset", what);
  return type;
}

// Short strings: fixed length (the H5MD convention).
void attr_string(const Context& c, hid_t loc, const std::string& name, const std::string& value) {
  Handle type = fixed_string_type(c, value.size(), "attribute " + name);
  write_attr(c, loc, name, type.get(), type.get(), {}, value.c_str());  // c_str: >= 1 byte
}

void attr_string_array(const Context& c, hid_t loc, const std::string& name,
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
void attr_vlen_string(const Context& c, hid_t loc, const std::string& name,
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
void write_dataset(const Context& c, hid_t loc, const std::string& name, hid_t file_type,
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

std::vector<double> flatten(const std::vector<engine::Vec3>& v) {
  std::vector<double> out;
  out.reserve(3 * v.size());
  for (const auto& a : v) {
    out.push_back(a.x);
    out.push_back(a.y);
    out.push_back(a.z);
  }
  return out;
}

const char* mode_name(engine::Mode m) {
  return m == engine::Mode::stress ? "stress" : "volume";
}

// ---------------------------------------------------------------- file contents

void write_parameters(const Context& c, hid_t file, const engine::RunParams& p,
                      const std::string& params_json) {
  Handle g = make_group(c, file, "parameters");
  const hid_t id = g.get();
  attr_vlen_string(c, id, "json", params_json);
  attr_string(c, id, "mode", mode_name(p.mode));
  attr_scalar(c, id, "nu", p.nu);
  attr_scalar(c, id, "tstar", p.tstar);
  attr_scalar(c, id, "kstar", p.kstar);
  attr_scalar(c, id, "mu", p.mu);
  attr_scalar(c, id, "eps", p.eps);
  attr_string(c, id, "law", p.law);
  attr_scalar(c, id, "exponent", p.exponent);
  attr_string(c, id, "damping", p.damping);
  attr_string(c, id, "tangential", p.tangential);
  attr_string(c, id, "friction", p.friction);
  attr_string(c, id, "coulomb_cap", p.coulomb_cap);
  attr_string(c, id, "torque_arm", p.torque_arm);
  attr_scalar(c, id, "friction_alpha", p.friction_alpha);
  attr_scalar(c, id, "friction_fref", p.friction_fref);
  attr_string(c, id, "cohesion", p.cohesion);
  attr_scalar(c, id, "cohesion_force", p.cohesion_force);
  attr_string(c, id, "rolling", p.rolling);
  attr_scalar(c, id, "rolling_mu", p.rolling_mu);
  attr_scalar(c, id, "kt_ratio", p.kt_ratio);
  attr_scalar(c, id, "particles", p.particles);
  attr_scalar(c, id, "polydispersity", p.polydispersity);
  attr_scalar(c, id, "seed", static_cast<std::uint64_t>(p.seed));
  attr_scalar(c, id, "target_se", p.target_se);
  attr_scalar(c, id, "max_strain", p.max_strain);
  attr_scalar(c, id, "dt_fraction", p.dt_fraction);
  attr_scalar(c, id, "growth_strain", p.growth_strain);
  attr_scalar(c, id, "block_strain", p.block_strain);
  attr_scalar(c, id, "min_blocks", p.min_blocks);
  attr_scalar(c, id, "skin", p.skin);
  attr_scalar(c, id, "overlap_mean_limit", p.overlap_mean_limit);
  attr_scalar(c, id, "overlap_max_limit", p.overlap_max_limit);
}

void write_timeseries(const Context& c, hid_t file, const engine::TimeSeries& ts) {
  Handle g = make_group(c, file, "timeseries", /*track_order=*/true);  // keeps column order
  attr_scalar(c, g.get(), "steady_start_row", ts.steady_start_row);
  for (const auto& [name, values] : ts.columns)
    write_dataset(c, g.get(), name, Num<double>::file(), Num<double>::mem(), {values.size()},
                  values.data());
}

void write_summary(const Context& c, hid_t file, const engine::RunSummary& s,
                   const std::string& summary_json) {
  Handle g = make_group(c, file, "summary");
  const hid_t id = g.get();
  attr_vlen_string(c, id, "json", summary_json);
  attr_string(c, id, "status", s.status);
  attr_string(c, id, "reason", s.reason);
  // stress_yy, ..., and their standard errors stress_yy_se, ...
  const std::pair<const char*, const engine::StressComponents*> tensors[] = {{"", &s.stress},
                                                                             {"_se", &s.stress_se}};
  for (const auto& [suffix, t] : tensors) {
    const std::pair<const char*, double> comps[] = {
        {"xx", t->xx}, {"yy", t->yy}, {"zz", t->zz}, {"xy", t->xy}, {"yx", t->yx}};
    for (const auto& [comp, value] : comps)
      dataset_scalar(c, id, std::string("stress_") + comp + suffix, value);
  }
  dataset_scalar(c, id, "stress_ratio", s.stress_ratio);
  dataset_scalar(c, id, "stress_ratio_se", s.stress_ratio_se);
  dataset_scalar(c, id, "nu", s.nu);
  dataset_scalar(c, id, "nu_se", s.nu_se);
  dataset_scalar(c, id, "inertial_number", s.inertial_number);
  dataset_scalar(c, id, "coordination", s.coordination);
  dataset_scalar(c, id, "coordination_se", s.coordination_se);
  dataset_scalar(c, id, "contact_time_ratio", s.contact_time_ratio);
  dataset_scalar(c, id, "granular_temperature", s.granular_temperature);
  dataset_scalar(c, id, "overlap_mean", s.overlap_mean);
  dataset_scalar(c, id, "overlap_max", s.overlap_max);
  dataset_scalar(c, id, "sliding_fraction", s.sliding_fraction);
  dataset_scalar(c, id, "contact_force_mean", s.contact_force_mean);
  dataset_scalar(c, id, "strain", s.strain);
  dataset_scalar(c, id, "transient_strain", s.transient_strain);
  dataset_scalar(c, id, "steps", static_cast<std::int64_t>(s.steps));
  dataset_scalar(c, id, "contact_events", static_cast<std::int64_t>(s.contact_events));
}

void write_particles(const Context& c, hid_t file, const engine::Snapshot& snap, long steps) {
  Handle particles = make_group(c, file, "particles");
  Handle all = make_group(c, particles.get(), "all");
  const hid_t id = all.get();
  const hsize_t n = snap.pos.size();
  const auto step = static_cast<std::int64_t>(steps);
  write_element(c, id, "position", step, snap.time, {n, 3}, flatten(snap.pos));
  write_element(c, id, "velocity", step, snap.time, {n, 3}, flatten(snap.vel));
  write_element(c, id, "angular_velocity", step, snap.time, {n, 3}, flatten(snap.omega));
  write_element(c, id, "diameter", step, snap.time, {n}, snap.diameter);
  write_element(c, id, "id", step, snap.time, {n}, snap.id);

  // H5MD box of a triclinic cell: edges holds the lattice vectors as rows. The Lees-Edwards
  // boundary is represented as the sheared cell a = (lx,0,0), b = (tilt,ly,0), c = (0,0,lz):
  // the offset of the +y image in x is the tilt of b, also stored as lees_edwards_offset.
  const engine::ShearBox& b = snap.box;
  Handle box = make_group(c, id, "box");
  attr_scalar(c, box.get(), "dimension", 3);
  attr_string_array(c, box.get(), "boundary", {"periodic", "periodic", "periodic"});
  attr_scalar(c, box.get(), "lees_edwards_offset", b.tilt);
  attr_scalar(c, box.get(), "shear_rate", b.shear_rate);
  const double edges[9] = {b.lx, 0, 0, b.tilt, b.ly, 0, 0, 0, b.lz};
  write_dataset(c, box.get(), "edges", Num<double>::file(), Num<double>::mem(), {3, 3}, edges);
  // Coordinates are centred on 0, so the cell's lower corner is -(a + b + c) / 2.
  const double offset[3] = {-0.5 * (b.lx + b.tilt), -0.5 * b.ly, -0.5 * b.lz};
  write_dataset(c, box.get(), "offset", Num<double>::file(), Num<double>::mem(), {3}, offset);
}

void write_h5(const Context& c, const std::string& file_path, const engine::RunResult& result,
              const std::string& summary_json, const std::string& params_json) {
  Handle fapl = c.own(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "H5Pcreate", "file access list");
  // SEMI: closing the file fails if an object were still open, instead of deferring the flush.
  c.check(H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_SEMI), "H5Pset_fclose_degree", file_path);
  Handle file = c.own(H5Fcreate(file_path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()),
                      H5Fclose, "H5Fcreate", file_path);
  {
    const hid_t root = file.get();
    const engine::RunSummary& s = result.summary;
    attr_string(c, root, "engine_version", s.engine_version);
    attr_string(c, root, "created_by", "regimemap");

    Handle h5md = make_group(c, root, "h5md");
    const int version[2] = {1, 1};
    write_attr(c, h5md.get(), "version", Num<int>::file(), Num<int>::mem(), {2}, version);
    Handle author = make_group(c, h5md.get(), "author");
    attr_string(c, author.get(), "name", "regimemap");
    Handle creator = make_group(c, h5md.get(), "creator");
    attr_string(c, creator.get(), "name", "regimemap");
    attr_string(c, creator.get(), "version", s.engine_version);

    write_parameters(c, root, s.params, params_json);
    write_timeseries(c, root, result.series);
    write_summary(c, root, s, summary_json);
    write_particles(c, root, result.final_state, s.steps);
  }
  c.check(file.close(), "H5Fclose", file_path);
}

// ---------------------------------------------------------------- XDMF sidecar

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char ch : s) {
    switch (ch) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += ch;
    }
  }
  return out;
}

std::string format_double(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// A HyperSlab DataItem selecting frame 0 of an H5MD value dataset of shape [1, N(, 3)], presented
// with the dims ParaView expects: "N 3" for vectors and geometry, "N" for scalars.
std::string xdmf_slab(const std::string& h5_name, const std::string& element, std::size_t n,
                      int components, const char* number_type, int precision) {
  const std::string ns = std::to_string(n);
  const bool vec = components > 1;
  const std::string cs = std::to_string(components);
  std::string x;
  x += "        <DataItem ItemType=\"HyperSlab\" Type=\"HyperSlab\" Dimensions=\"" + ns +
       (vec ? " " + cs : "") + "\">\n";
  x += std::string("          <DataItem Dimensions=\"3 ") + (vec ? "3" : "2") +
       "\" NumberType=\"UInt\" Format=\"XML\">" +
       (vec ? "0 0 0 1 1 1 1 " + ns + " " + cs : "0 0 1 1 1 " + ns) + "</DataItem>\n";
  x += "          <DataItem Dimensions=\"1 " + ns + (vec ? " " + cs : "") + "\" NumberType=\"" +
       number_type + "\" Precision=\"" + std::to_string(precision) + "\" Format=\"HDF\">" +
       xml_escape(h5_name) + ":/particles/all/" + element + "/value</DataItem>\n";
  x += "        </DataItem>\n";
  return x;
}

std::string xdmf_text(const std::string& h5_name, std::size_t n, double time) {
  const std::string ns = std::to_string(n);
  std::string x;
  x += "<?xml version=\"1.0\" ?>\n";
  x += "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n";
  x += "<Xdmf Version=\"3.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n";
  x += "  <Domain>\n";
  x += "    <Grid Name=\"particles\" GridType=\"Uniform\">\n";
  x += "      <Time Value=\"" + format_double(time) + "\"/>\n";
  x += "      <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" + ns +
       "\" NodesPerElement=\"1\"/>\n";
  x += "      <Geometry GeometryType=\"XYZ\">\n";
  x += xdmf_slab(h5_name, "position", n, 3, "Float", 8);
  x += "      </Geometry>\n";
  struct Field {
    const char *name, *kind;
    int components;
    const char* number_type;
    int precision;
  };
  const Field fields[] = {{"velocity", "Vector", 3, "Float", 8},
                          {"angular_velocity", "Vector", 3, "Float", 8},
                          {"diameter", "Scalar", 1, "Float", 8},
                          {"id", "Scalar", 1, "Int", 4}};
  for (const Field& f : fields) {
    x += std::string("      <Attribute Name=\"") + f.name + "\" AttributeType=\"" + f.kind +
         "\" Center=\"Node\">\n";
    x += xdmf_slab(h5_name, f.name, n, f.components, f.number_type, f.precision);
    x += "      </Attribute>\n";
  }
  x += "    </Grid>\n";
  x += "  </Domain>\n";
  x += "</Xdmf>\n";
  return x;
}

// ---------------------------------------------------------------- atomic replace

[[noreturn]] void fail_errno(const Context& c, const std::string& call, const std::string& what) {
  c.fail(call + " failed for " + what + " (" + std::strerror(errno) + ")");
}

void fsync_file(const Context& c, const std::string& p) {
  const int fd = ::open(p.c_str(), O_RDONLY);
  if (fd < 0) fail_errno(c, "open", p);
  const int rc = ::fsync(fd);
  const int saved = errno;
  ::close(fd);
  errno = saved;
  if (rc != 0 && errno != EINVAL) fail_errno(c, "fsync", p);  // EINVAL: fs without fsync
}

void write_text(const Context& c, const std::string& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  if (!out) fail_errno(c, "open", p);
  out << text;
  out.close();
  if (!out) c.fail("writing " + p + " failed");
}

std::string dir_of(const std::string& p) {
  const auto slash = p.find_last_of('/');
  if (slash == std::string::npos) return ".";
  return slash == 0 ? "/" : p.substr(0, slash);
}
std::string base_of(const std::string& p) {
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

void validate(const Context& c, const engine::RunResult& result) {
  const engine::Snapshot& s = result.final_state;
  const std::size_t n = s.pos.size();
  if (n > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    c.fail("too many particles: " + std::to_string(n));
  auto same = [&](std::size_t size, const char* what) {
    if (size != n)
      c.fail(std::string("final_state.") + what + " has " + std::to_string(size) +
             " entries, final_state.pos has " + std::to_string(n));
  };
  same(s.vel.size(), "vel");
  same(s.omega.size(), "omega");
  same(s.diameter.size(), "diameter");
  same(s.id.size(), "id");
  for (const auto& [name, values] : result.series.columns) {
    (void)values;
    if (name.empty() || name == "." || name.find('/') != std::string::npos)
      c.fail("invalid time-series column name '" + name + "'");
  }
}

// ---------------------------------------------------------------- reading helpers

std::string read_string_attr(const Context& c, hid_t loc, const std::string& name) {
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

int read_int_attr(const Context& c, hid_t loc, const std::string& name) {
  const std::string what = "attribute " + name + " of " + object_name(loc);
  Handle attr = c.own(H5Aopen(loc, name.c_str(), H5P_DEFAULT), H5Aclose, "H5Aopen", what);
  Handle space = c.own(H5Aget_space(attr.get()), H5Sclose, "H5Aget_space", what);
  if (H5Sget_simple_extent_npoints(space.get()) != 1) c.fail(what + " is not a scalar");
  int value = 0;
  c.check(H5Aread(attr.get(), H5T_NATIVE_INT, &value), "H5Aread", what);
  return value;
}

std::vector<hsize_t> dims_of(const Context& c, hid_t ds, const std::string& what) {
  Handle space = c.own(H5Dget_space(ds), H5Sclose, "H5Dget_space", what);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) c.fail_call("H5Sget_simple_extent_ndims", what);
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0)
    c.check(H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr),
            "H5Sget_simple_extent_dims", what);
  return dims;
}

std::vector<double> read_series(const Context& c, hid_t group, const std::string& name) {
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
std::vector<std::string> link_names(const Context& c, hid_t group) {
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

// The last frame of /particles/all/position/value, flattened; sets particles.
std::vector<double> read_positions(const Context& c, hid_t file, int& particles) {
  const std::string what = "/particles/all/position/value";
  Handle ds = c.own(H5Dopen2(file, what.c_str(), H5P_DEFAULT), H5Dclose, "H5Dopen2", what);
  const auto dims = dims_of(c, ds.get(), what);
  if (dims.size() != 3 || dims[0] < 1 || dims[2] != 3)
    c.fail(what + " does not have shape [frames >= 1, N, 3]");
  if (dims[1] > static_cast<hsize_t>(std::numeric_limits<int>::max()))
    c.fail(what + " has too many particles");
  particles = static_cast<int>(dims[1]);
  std::vector<double> xyz(dims[1] * 3);
  if (xyz.empty()) return xyz;
  Handle file_space = c.own(H5Dget_space(ds.get()), H5Sclose, "H5Dget_space", what);
  const hsize_t start[3] = {dims[0] - 1, 0, 0};
  const hsize_t count[3] = {1, dims[1], 3};
  c.check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr),
          "H5Sselect_hyperslab", what);
  const hsize_t mem_dims[1] = {xyz.size()};
  Handle mem_space =
      c.own(H5Screate_simple(1, mem_dims, nullptr), H5Sclose, "H5Screate_simple", what);
  c.check(H5Dread(ds.get(), H5T_NATIVE_DOUBLE, mem_space.get(), file_space.get(), H5P_DEFAULT,
                  xyz.data()),
          "H5Dread", what);
  return xyz;
}

}  // namespace

void write_run_file(const std::string& path, const engine::RunResult& result,
                    const std::string& summary_json, const std::string& params_json) {
  const Context c("write_run_file", path);
  validate(c, result);
  const std::string h5_tmp = path + ".tmp";
  const std::string xdmf_path = path + ".xdmf";
  const std::string xdmf_tmp = xdmf_path + ".tmp";
  TempFiles temps;
  {
    std::lock_guard<std::mutex> lock(hdf5_mutex());
    QuietErrors quiet;
    temps.paths.push_back(h5_tmp);
    write_h5(c, h5_tmp, result, summary_json, params_json);
  }
  temps.paths.push_back(xdmf_tmp);
  write_text(c, xdmf_tmp,
             xdmf_text(base_of(path), result.final_state.pos.size(), result.final_state.time));
  fsync_file(c, h5_tmp);
  fsync_file(c, xdmf_tmp);
  // The sidecar first: a run file under its final name always has its sidecar.
  if (std::rename(xdmf_tmp.c_str(), xdmf_path.c_str()) != 0) fail_errno(c, "rename", xdmf_tmp);
  if (std::rename(h5_tmp.c_str(), path.c_str()) != 0) fail_errno(c, "rename", h5_tmp);
  temps.paths.clear();
  // Make the renames durable; best effort (the files are already in place).
  const int dir_fd = ::open(dir_of(path).c_str(), O_RDONLY | O_DIRECTORY);
  if (dir_fd >= 0) {
    ::fsync(dir_fd);
    ::close(dir_fd);
  }
}

RunFileContents read_run_file(const std::string& path) {
  const Context c("read_run_file", path);
  std::lock_guard<std::mutex> lock(hdf5_mutex());
  QuietErrors quiet;
  Handle file =
      c.own(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "H5Fopen", path);
  RunFileContents out;
  {
    Handle g =
        c.own(H5Gopen2(file.get(), "/summary", H5P_DEFAULT), H5Gclose, "H5Gopen2", "/summary");
    out.summary_json = read_string_attr(c, g.get(), "json");
  }
  {
    Handle g = c.own(H5Gopen2(file.get(), "/parameters", H5P_DEFAULT), H5Gclose, "H5Gopen2",
                     "/parameters");
    out.params_json = read_string_attr(c, g.get(), "json");
  }
  {
    Handle g = c.own(H5Gopen2(file.get(), "/timeseries", H5P_DEFAULT), H5Gclose, "H5Gopen2",
                     "/timeseries");
    out.steady_start_row = read_int_attr(c, g.get(), "steady_start_row");
    out.series_names = link_names(c, g.get());
    for (const auto& name : out.series_names) out.series[name] = read_series(c, g.get(), name);
  }
  out.position_xyz = read_positions(c, file.get(), out.particles);
  return out;
}

}  // namespace regimemap::io
