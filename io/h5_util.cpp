#include "io/h5_util.hpp"

#include <fmt/format.h>

#include <limits>
#include <type_traits>

namespace gg::h5 {

ErrorSilencer::ErrorSilencer() {
  H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}
ErrorSilencer::~ErrorSilencer() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }

Handle &Handle::operator=(Handle &&o) noexcept {
  if (this != &o) {
    reset();
    id_ = o.id_;
    close_ = o.close_;
    o.id_ = -1;
  }
  return *this;
}

void Handle::reset() {
  if (id_ >= 0 && close_) close_(id_);
  id_ = -1;
}

void Handle::close(const std::string &what) {
  if (id_ < 0) return;
  const herr_t rc = close_(id_);
  id_ = -1;
  if (rc < 0) throw H5Failure("HDF5: could not close " + what);
}

namespace {

Handle check(hid_t id, Handle::Closer c, const std::string &what) {
  if (id < 0) throw H5Failure("HDF5: could not " + what);
  return Handle(id, c);
}

void checkRc(herr_t rc, const std::string &what) {
  if (rc < 0) throw H5Failure("HDF5: could not " + what);
}

template <class T>
hid_t nativeType();
template <> hid_t nativeType<double>() { return H5T_NATIVE_DOUBLE; }
template <> hid_t nativeType<uint32_t>() { return H5T_NATIVE_UINT32; }
template <> hid_t nativeType<int32_t>() { return H5T_NATIVE_INT32; }
template <> hid_t nativeType<int64_t>() { return H5T_NATIVE_INT64; }
template <> hid_t nativeType<uint64_t>() { return H5T_NATIVE_UINT64; }

template <class T>
void writeND(hid_t loc, const std::string &name, const T *data, int rank, const hsize_t *dims) {
  Handle space = check(H5Screate_simple(rank, dims, nullptr), H5Sclose, "create a dataspace for " + name);
  Handle dset = check(H5Dcreate2(loc, name.c_str(), nativeType<T>(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                      H5Dclose, "create dataset " + name);
  hsize_t n = 1;
  for (int k = 0; k < rank; ++k) n *= dims[k];
  if (n > 0) checkRc(H5Dwrite(dset.get(), nativeType<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "write dataset " + name);
  dset.close("dataset " + name);
}

template <class T>
std::vector<T> read1D(hid_t loc, const std::string &name, H5T_class_t cls) {
  if (!exists(loc, name)) throw H5Failure("dataset '" + name + "' is missing");
  Handle dset = check(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose, "open dataset " + name);
  Handle type = check(H5Dget_type(dset.get()), H5Tclose, "read the type of dataset " + name);
  if (H5Tget_class(type.get()) != cls)
    throw H5Failure(fmt::format("dataset '{}' has the wrong element type", name));
  Handle space = check(H5Dget_space(dset.get()), H5Sclose, "read the shape of dataset " + name);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank != 1) throw H5Failure(fmt::format("dataset '{}' has rank {}, expected a 1-D array", name, rank));
  hsize_t n = 0;
  H5Sget_simple_extent_dims(space.get(), &n, nullptr);
  std::vector<T> out(n);
  if (n > 0)
    checkRc(H5Dread(dset.get(), nativeType<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
            "read dataset " + name + " (is the file truncated?)");
  return out;
}

template <class T>
void writeScalarAttr(hid_t obj, const std::string &name, T v) {
  Handle space = check(H5Screate(H5S_SCALAR), H5Sclose, "create a scalar dataspace");
  Handle attr = check(H5Acreate2(obj, name.c_str(), nativeType<T>(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
                      H5Aclose, "create attribute " + name);
  checkRc(H5Awrite(attr.get(), nativeType<T>(), &v), "write attribute " + name);
}

template <class T>
T readScalarAttr(hid_t obj, const std::string &name, H5T_class_t cls) {
  if (!hasAttribute(obj, name)) throw H5Failure("attribute '" + name + "' is missing");
  Handle attr = check(H5Aopen(obj, name.c_str(), H5P_DEFAULT), H5Aclose, "open attribute " + name);
  Handle type = check(H5Aget_type(attr.get()), H5Tclose, "read the type of attribute " + name);
  if (H5Tget_class(type.get()) != cls) throw H5Failure("attribute '" + name + "' has the wrong type");
  Handle space = check(H5Aget_space(attr.get()), H5Sclose, "read the shape of attribute " + name);
  if (H5Sget_simple_extent_npoints(space.get()) != 1) throw H5Failure("attribute '" + name + "' is not a scalar");
  T v{};
  checkRc(H5Aread(attr.get(), nativeType<T>(), &v), "read attribute " + name);
  return v;
}

}  // namespace

Handle createFile(const std::string &path) {
  return check(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose, "create file " + path);
}

Handle openFileReadOnly(const std::string &path) {
  if (H5Fis_hdf5(path.c_str()) <= 0) throw H5Failure("not an HDF5 file, or truncated");
  return check(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose, "open the file (truncated or damaged?)");
}

Handle createGroup(hid_t loc, const std::string &name) {
  return check(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose, "create group " + name);
}

Handle openGroup(hid_t loc, const std::string &name) {
  if (!exists(loc, name)) throw H5Failure("group '" + name + "' is missing");
  return check(H5Gopen2(loc, name.c_str(), H5P_DEFAULT), H5Gclose, "open group " + name);
}

bool exists(hid_t loc, const std::string &name) { return H5Lexists(loc, name.c_str(), H5P_DEFAULT) > 0; }
bool hasAttribute(hid_t obj, const std::string &name) { return H5Aexists(obj, name.c_str()) > 0; }

void writeDataset(hid_t loc, const std::string &name, std::span<const double> d) {
  const hsize_t n = d.size();
  writeND(loc, name, d.data(), 1, &n);
}
void writeDataset(hid_t loc, const std::string &name, std::span<const uint32_t> d) {
  const hsize_t n = d.size();
  writeND(loc, name, d.data(), 1, &n);
}
void writeDataset(hid_t loc, const std::string &name, std::span<const int32_t> d) {
  const hsize_t n = d.size();
  writeND(loc, name, d.data(), 1, &n);
}
void writeDataset2D(hid_t loc, const std::string &name, std::span<const double> d, hsize_t rows, hsize_t cols) {
  if (d.size() != rows * cols) throw H5Failure(fmt::format("dataset {}: {} values for a {} x {} array", name, d.size(), rows, cols));
  const hsize_t dims[2] = {rows, cols};
  writeND(loc, name, d.data(), 2, dims);
}

template <class T>
void writeVirtualDataset(hid_t loc, const std::string &name, const std::string &source, std::span<const VirtualPart> parts) {
  hsize_t total = 0;
  for (const VirtualPart &p : parts) total += p.count;
  Handle space = check(H5Screate_simple(1, &total, nullptr), H5Sclose, "create a dataspace for " + name);
  Handle dcpl = check(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "create the properties of " + name);
  const T fill = std::numeric_limits<T>::has_quiet_NaN ? std::numeric_limits<T>::quiet_NaN()
                 : std::is_signed_v<T>                   ? std::numeric_limits<T>::lowest()
                                                         : std::numeric_limits<T>::max();
  checkRc(H5Pset_fill_value(dcpl.get(), nativeType<T>(), &fill), "set the fill value of " + name);
  hsize_t at = 0;
  for (const VirtualPart &p : parts) {
    if (p.count == 0) continue;  // an empty selection cannot be mapped
    Handle src = check(H5Screate_simple(1, &p.count, nullptr), H5Sclose, "create a source dataspace for " + name);
    checkRc(H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, &at, nullptr, &p.count, nullptr), "select a part of " + name);
    checkRc(H5Pset_virtual(dcpl.get(), space.get(), p.file.c_str(), source.c_str(), src.get()),
            "map " + p.file + " into " + name);
    at += p.count;
  }
  checkRc(H5Sselect_all(space.get()), "select all of " + name);
  Handle dset = check(H5Dcreate2(loc, name.c_str(), nativeType<T>(), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                      H5Dclose, "create virtual dataset " + name);
  dset.close("virtual dataset " + name);
}
template void writeVirtualDataset<double>(hid_t, const std::string &, const std::string &,
                                                   std::span<const VirtualPart>);
template void writeVirtualDataset<uint32_t>(hid_t, const std::string &, const std::string &,
                                                   std::span<const VirtualPart>);
template void writeVirtualDataset<int32_t>(hid_t, const std::string &, const std::string &,
                                                   std::span<const VirtualPart>);

std::vector<std::string> virtualSourceFiles(hid_t loc, const std::string &name) {
  if (!exists(loc, name)) throw H5Failure("dataset '" + name + "' is missing");
  Handle dset = check(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose, "open dataset " + name);
  Handle dcpl = check(H5Dget_create_plist(dset.get()), H5Pclose, "read the properties of " + name);
  std::vector<std::string> files;
  if (H5Pget_layout(dcpl.get()) != H5D_VIRTUAL) return files;
  size_t n = 0;
  checkRc(H5Pget_virtual_count(dcpl.get(), &n), "count the sources of " + name);
  for (size_t k = 0; k < n; ++k) {
    const ssize_t len = H5Pget_virtual_filename(dcpl.get(), k, nullptr, 0);
    if (len < 0) throw H5Failure("cannot read a source file name of " + name);
    std::string f(static_cast<std::size_t>(len) + 1, '\0');
    H5Pget_virtual_filename(dcpl.get(), k, f.data(), f.size());
    f.resize(static_cast<std::size_t>(len));
    files.push_back(std::move(f));
  }
  return files;
}

std::vector<double> readDoubles(hid_t loc, const std::string &name) { return read1D<double>(loc, name, H5T_FLOAT); }
std::vector<int32_t> readInt32(hid_t loc, const std::string &name) { return read1D<int32_t>(loc, name, H5T_INTEGER); }
std::vector<uint32_t> readUInt32(hid_t loc, const std::string &name) { return read1D<uint32_t>(loc, name, H5T_INTEGER); }

std::vector<double> readDoubles2D(hid_t loc, const std::string &name, hsize_t &rows, hsize_t &cols) {
  if (!exists(loc, name)) throw H5Failure("dataset '" + name + "' is missing");
  Handle dset = check(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose, "open dataset " + name);
  Handle space = check(H5Dget_space(dset.get()), H5Sclose, "read the shape of dataset " + name);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank != 2) throw H5Failure(fmt::format("dataset '{}' has rank {}, expected a 2-D array", name, rank));
  hsize_t dims[2] = {0, 0};
  H5Sget_simple_extent_dims(space.get(), dims, nullptr);
  rows = dims[0];
  cols = dims[1];
  std::vector<double> out(rows * cols);
  if (!out.empty())
    checkRc(H5Dread(dset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
            "read dataset " + name + " (is the file truncated?)");
  return out;
}

void writeAttribute(hid_t obj, const std::string &name, double v) { writeScalarAttr(obj, name, v); }
void writeAttribute(hid_t obj, const std::string &name, int64_t v) { writeScalarAttr(obj, name, v); }
void writeAttribute(hid_t obj, const std::string &name, uint64_t v) { writeScalarAttr(obj, name, v); }

void writeAttribute(hid_t obj, const std::string &name, const std::string &v) {
  Handle type = check(H5Tcopy(H5T_C_S1), H5Tclose, "copy the string type");
  checkRc(H5Tset_size(type.get(), v.empty() ? 1 : v.size()), "size a string type");
  checkRc(H5Tset_strpad(type.get(), H5T_STR_NULLPAD), "pad a string type");
  Handle space = check(H5Screate(H5S_SCALAR), H5Sclose, "create a scalar dataspace");
  Handle attr = check(H5Acreate2(obj, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                      "create attribute " + name);
  const char zero = 0;
  checkRc(H5Awrite(attr.get(), type.get(), v.empty() ? &zero : v.data()), "write attribute " + name);
}

double readAttributeDouble(hid_t obj, const std::string &name) { return readScalarAttr<double>(obj, name, H5T_FLOAT); }
int64_t readAttributeInt(hid_t obj, const std::string &name) { return readScalarAttr<int64_t>(obj, name, H5T_INTEGER); }
uint64_t readAttributeUInt(hid_t obj, const std::string &name) { return readScalarAttr<uint64_t>(obj, name, H5T_INTEGER); }

std::string readAttributeString(hid_t obj, const std::string &name) {
  if (!hasAttribute(obj, name)) throw H5Failure("attribute '" + name + "' is missing");
  Handle attr = check(H5Aopen(obj, name.c_str(), H5P_DEFAULT), H5Aclose, "open attribute " + name);
  Handle type = check(H5Aget_type(attr.get()), H5Tclose, "read the type of attribute " + name);
  if (H5Tget_class(type.get()) != H5T_STRING) throw H5Failure("attribute '" + name + "' is not a string");
  if (H5Tis_variable_str(type.get()) > 0) throw H5Failure("attribute '" + name + "' is a variable-length string");
  const std::size_t n = H5Tget_size(type.get());
  std::string s(n, '\0');
  checkRc(H5Aread(attr.get(), type.get(), s.data()), "read attribute " + name);
  s.resize(s.find('\0') == std::string::npos ? n : s.find('\0'));
  return s;
}

}  // namespace gg::h5
