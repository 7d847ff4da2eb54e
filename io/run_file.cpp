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

#include "engine/param_table.hpp"
#include "io/hdf5_support.hpp"

namespace regimemap::io {
namespace {

using namespace detail;

// ---------------------------------------------------------------- file contents

void write_parameters(const Context& c, hid_t file, const engine::RunParams& p,
                      const std::string& params_json) {
  Handle g = make_group(c, file, "parameters");
  const hid_t id = g.get();
  attr_vlen_string(c, id, "json", params_json);
  // every row of the parameter table, as the run used it (defaults resolved), so a file
  // is read without the engine's rules
  for (const engine::ParamSpec& s : engine::param_table()) {
    const engine::ParamValue v = engine::canonical_value(s, p);
    if (const auto* x = std::get_if<double>(&v)) attr_scalar(c, id, s.name, *x);
    if (const auto* x = std::get_if<long long>(&v))
      attr_scalar(c, id, s.name, static_cast<int>(*x));
    if (const auto* x = std::get_if<std::uint64_t>(&v)) attr_scalar(c, id, s.name, *x);
    if (const auto* x = std::get_if<std::string>(&v)) attr_string(c, id, s.name, *x);
  }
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
  Handle file = open_for_reading(c, path);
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

struct RunFileStream::Impl {
  Context c;
  Handle file, group;
  std::vector<std::pair<std::string, Handle>> columns;
  std::size_t rows = 0;
  explicit Impl(const std::string& path) : c("RunFileStream", path) {}
};

RunFileStream::RunFileStream(const std::string& path, const engine::RunParams& params,
                             const std::string& params_json, const std::string& engine_version)
    : impl_(new Impl(path)) {
  try {
    const Context& c = impl_->c;
    std::lock_guard<std::mutex> lock(hdf5_mutex());
    QuietErrors quiet;
    Handle fapl = c.own(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "H5Pcreate", "file access list");
    c.check(H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG), "H5Pset_fclose_degree", path);
    impl_->file = c.own(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose,
                        "H5Fcreate", path);
    const hid_t root = impl_->file.get();
    attr_string(c, root, "engine_version", engine_version);
    attr_string(c, root, "created_by", "regimemap");
    attr_string(c, root, "status", "running");
    write_parameters(c, root, params, params_json);
    impl_->group = make_group(c, root, "timeseries", /*track_order=*/true);
    c.check(H5Fflush(root, H5F_SCOPE_LOCAL), "H5Fflush", path);
  } catch (...) {
    delete impl_;
    throw;
  }
}

RunFileStream::~RunFileStream() {
  std::lock_guard<std::mutex> lock(hdf5_mutex());
  QuietErrors quiet;
  delete impl_;
}

std::size_t RunFileStream::rows() const {
  return impl_->rows;
}

void RunFileStream::append(const engine::TimeSeries& ts, std::size_t first_row) {
  Impl& im = *impl_;
  const Context& c = im.c;
  std::lock_guard<std::mutex> lock(hdf5_mutex());
  QuietErrors quiet;
  if (first_row > im.rows)
    c.fail("append at row " + std::to_string(first_row) + " after " + std::to_string(im.rows));
  const hsize_t n = ts.rows();
  const hsize_t end = first_row + n;
  for (const auto& column : ts.columns) {
    // (not a structured binding: clang 14, which builds the fuzzer, cannot capture one)
    const std::string& name = column.first;
    const auto& values = column.second;
    if (values.size() != n) c.fail("time-series column " + name + " has a different length");
    auto it = std::find_if(im.columns.begin(), im.columns.end(),
                           [&](const auto& col) { return col.first == name; });
    if (it == im.columns.end()) {
      if (im.rows > 0) c.fail("time-series column " + name + " appeared after the first rows");
      if (name.empty() || name.find('/') != std::string::npos || name == ".")
        c.fail("invalid time-series column name '" + name + "'");
      const std::string what = member(im.group.get(), name);
      const hsize_t zero = 0, unlimited = H5S_UNLIMITED, chunk = 1024;
      Handle space =
          c.own(H5Screate_simple(1, &zero, &unlimited), H5Sclose, "H5Screate_simple", what);
      Handle dcpl = c.own(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "H5Pcreate", what);
      c.check(H5Pset_chunk(dcpl.get(), 1, &chunk), "H5Pset_chunk", what);
      im.columns.emplace_back(
          name, c.own(H5Dcreate2(im.group.get(), name.c_str(), H5T_IEEE_F64LE, space.get(),
                                 H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                      H5Dclose, "H5Dcreate2", what));
      it = im.columns.end() - 1;
    }
    const hid_t ds = it->second.get();
    const std::string what = member(im.group.get(), name);
    const hsize_t size = std::max<hsize_t>(end, im.rows);
    c.check(H5Dset_extent(ds, &size), "H5Dset_extent", what);
    if (n == 0) continue;
    Handle file_space = c.own(H5Dget_space(ds), H5Sclose, "H5Dget_space", what);
    const hsize_t start = first_row;
    c.check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &start, nullptr, &n, nullptr),
            "H5Sselect_hyperslab", what);
    Handle mem_space = c.own(H5Screate_simple(1, &n, nullptr), H5Sclose, "H5Screate_simple", what);
    c.check(H5Dwrite(ds, H5T_NATIVE_DOUBLE, mem_space.get(), file_space.get(), H5P_DEFAULT,
                     values.data()),
            "H5Dwrite", what);
  }
  im.rows = std::max<std::size_t>(end, im.rows);
  c.check(H5Fflush(im.file.get(), H5F_SCOPE_LOCAL), "H5Fflush", c.path());
}

std::vector<std::pair<std::string, std::vector<double>>> read_run_series(const std::string& path) {
  const Context c("read_run_series", path);
  std::lock_guard<std::mutex> lock(hdf5_mutex());
  QuietErrors quiet;
  Handle file = open_for_reading(c, path);
  Handle g =
      c.own(H5Gopen2(file.get(), "/timeseries", H5P_DEFAULT), H5Gclose, "H5Gopen2", "/timeseries");
  std::vector<std::pair<std::string, std::vector<double>>> out;
  for (const auto& name : link_names(c, g.get()))
    out.emplace_back(name, read_series(c, g.get(), name));
  return out;
}

}  // namespace regimemap::io
