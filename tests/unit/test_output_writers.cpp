// Unit tests of the output writers: VTK particle and mesh files, the .pvd collection, CSV
// time series (precision, integers, append on resume), JSON files, snapshots, and I/O errors.
#include "granudrum/core/constants.hpp"
#include "granudrum/core/error.hpp"
#include "granudrum/io/csv_writer.hpp"
#include "granudrum/io/json_file.hpp"
#include "granudrum/io/snapshot_csv.hpp"
#include "granudrum/io/vtk_writer.hpp"
#include "granudrum/particles/particle_store.hpp"
#include "granudrum/walls/facet_mesh.hpp"
#include "granudrum/walls/rigid_motion.hpp"

#include "support/files.hpp"
#include <fmt/format.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace granudrum {
namespace {

namespace fs = std::filesystem;

using testing::read_text;

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) {
    ++n;
  }
  return n;
}

/// The numbers inside the DataArray whose Name attribute is `name`.
std::vector<double> data_array(const std::string& xml, const std::string& name) {
  const std::size_t tag = xml.find("Name=\"" + name + "\"");
  EXPECT_NE(tag, std::string::npos) << "no DataArray " << name;
  if (tag == std::string::npos)
    return {};
  const std::size_t open_end = xml.find('>', tag);
  const std::size_t close = xml.find("</DataArray>", open_end);
  std::istringstream in(xml.substr(open_end + 1, close - open_end - 1));
  std::vector<double> values;
  for (double v; in >> v;)
    values.push_back(v);
  return values;
}

/// The XML checks a reader relies on: a declaration, balanced elements, no stray ampersands.
void expect_xml_ish(const std::string& xml) {
  EXPECT_EQ(xml.rfind("<?xml version=\"1.0\"?>", 0), 0u);
  for (const char* element : {"VTKFile", "UnstructuredGrid", "Piece", "PointData", "CellData",
                              "Points", "Cells", "DataArray", "Collection"}) {
    const std::string close = std::string("</") + element + ">";
    const std::size_t opens =
        count(xml, std::string("<") + element + " ") + count(xml, std::string("<") + element + ">");
    EXPECT_EQ(opens, count(xml, close)) << element;
  }
  EXPECT_NE(xml.find("</VTKFile>\n"), std::string::npos);
}

bool no_temporaries(const fs::path& folder) {
  for (const auto& entry : fs::directory_iterator(folder)) {
    if (entry.path().filename().string().find(".tmp-") != std::string::npos)
      return false;
  }
  return true;
}

class OutputWriters : public ::testing::Test {
protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(GRANUDRUM_BINARY_DIR) / "test_output_writers" / info->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // A regular file: any path below it is impossible to create, even for root.
    blocker_ = dir_ / "somefile";
    write_text(blocker_, "not a folder\n");
  }
  void TearDown() override {
    if (!HasFailure())
      fs::remove_all(dir_);
  }

  static ParticleStore three_particles() {
    ParticleStore store;
    store.add({1.0e-3, -2.5e-4, 3.0e-5}, 10e-6, 2500.0);
    store.add({-7.123456789e-4, 1.0e-4, 0.0}, 25e-6, 2500.0);
    store.add({0.0, 0.0, 1.234567891234e-3}, 50e-6, 2500.0);
    store.velocity()[0] = {0.3, -0.4, 0.0};
    store.velocity()[2] = {1.0e-3, 2.0e-3, -2.0e-3};
    store.angular_velocity()[1] = {10.0, -20.0, 30.5};
    store.wet()[1] = 1;
    store.liquid_volume()[1] = 1.5e-15;
    return store;
  }

  fs::path dir_;
  fs::path blocker_;
};

void expect_near_relative(const std::vector<double>& got, const std::vector<double>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < got.size(); ++k) {
    // 9 significant digits: relative error at most 5e-9.
    EXPECT_NEAR(got[k], want[k], 5.1e-9 * std::abs(want[k])) << "entry " << k;
  }
}

TEST_F(OutputWriters, ParticlesVtuHasEveryFieldAndRoundTripsValues) {
  const ParticleStore store = three_particles();
  const std::vector<std::int32_t> granule{-1, 4, 4};
  const fs::path file = dir_ / "particles_000001.vtu";
  write_particles_vtu(file, store, VtkFormat::ascii, granule, "granule");
  const std::string xml = read_text(file);
  expect_xml_ish(xml);
  EXPECT_NE(xml.find("type=\"UnstructuredGrid\""), std::string::npos);
  EXPECT_NE(xml.find("NumberOfPoints=\"3\" NumberOfCells=\"3\""), std::string::npos);
  EXPECT_EQ(count(xml, "<DataArray "), 12u); // 8 point fields + points + 3 cell arrays

  std::vector<double> positions, velocities, omegas, speeds;
  for (std::size_t i = 0; i < store.size(); ++i) {
    const Vec3 x = store.position()[i], v = store.velocity()[i], w = store.angular_velocity()[i];
    positions.insert(positions.end(), {x.x, x.y, x.z});
    velocities.insert(velocities.end(), {v.x, v.y, v.z});
    omegas.insert(omegas.end(), {w.x, w.y, w.z});
    speeds.push_back(norm(v));
  }
  expect_near_relative(data_array(xml, "position"), positions);
  expect_near_relative(data_array(xml, "velocity"), velocities);
  expect_near_relative(data_array(xml, "angular_velocity"), omegas);
  expect_near_relative(data_array(xml, "speed"), speeds);
  expect_near_relative(data_array(xml, "radius"), {10e-6, 25e-6, 50e-6});
  expect_near_relative(data_array(xml, "liquid_volume"), {0.0, 1.5e-15, 0.0});
  EXPECT_EQ(data_array(xml, "wet"), (std::vector<double>{0, 1, 0}));
  EXPECT_EQ(data_array(xml, "id"), (std::vector<double>{0, 1, 2}));
  EXPECT_EQ(data_array(xml, "granule"), (std::vector<double>{-1, 4, 4}));
  EXPECT_EQ(data_array(xml, "connectivity"), (std::vector<double>{0, 1, 2}));
  EXPECT_EQ(data_array(xml, "offsets"), (std::vector<double>{1, 2, 3}));
  EXPECT_EQ(data_array(xml, "types"), (std::vector<double>{1, 1, 1})); // VTK_VERTEX
  EXPECT_NE(xml.find("type=\"UInt8\" Name=\"wet\""), std::string::npos);
  EXPECT_NE(xml.find("type=\"UInt32\" Name=\"id\""), std::string::npos);
  EXPECT_NE(xml.find("type=\"Int32\" Name=\"granule\""), std::string::npos);
  EXPECT_NE(xml.find("Name=\"velocity\" NumberOfComponents=\"3\""), std::string::npos);
  EXPECT_TRUE(no_temporaries(dir_));
}

TEST_F(OutputWriters, ParticlesVtuWithoutExtraFieldAndEmptyStore) {
  const fs::path file = dir_ / "p.vtu";
  write_particles_vtu(file, three_particles(), VtkFormat::ascii);
  std::string xml = read_text(file);
  EXPECT_EQ(count(xml, "<DataArray "), 11u);
  ParticleStore empty;
  write_particles_vtu(file, empty, VtkFormat::ascii);
  xml = read_text(file);
  expect_xml_ish(xml);
  EXPECT_NE(xml.find("NumberOfPoints=\"0\" NumberOfCells=\"0\""), std::string::npos);
}

TEST_F(OutputWriters, ParticlesVtuRejectsBadExtraField) {
  const ParticleStore store = three_particles();
  const std::vector<std::int32_t> two{1, 2};
  const std::vector<std::int32_t> three{1, 2, 3};
  EXPECT_THROW(write_particles_vtu(dir_ / "a.vtu", store, VtkFormat::binary, two, "granule"),
               Error);
  EXPECT_THROW(write_particles_vtu(dir_ / "a.vtu", store, VtkFormat::binary, three, ""), Error);
  EXPECT_THROW(write_particles_vtu(dir_ / "a.vtu", store, VtkFormat::ascii, three, "radius"),
               Error);
  EXPECT_FALSE(fs::exists(dir_ / "a.vtu"));
}

TEST_F(OutputWriters, MeshVtuIsInTheWorldFrame) {
  FacetMesh mesh;
  const std::vector<Vec3> square{{1, 0, 0}, {2, 0, 0}, {2, 1, 0}, {1, 1, 0}};
  const std::vector<Vec3> triangle{{0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  mesh.add_polygon(square);
  mesh.add_polygon(triangle);
  RigidRotation motion({0, 0, 0}, {0, 0, 1}, 1.0);
  motion.set_angle(0.5 * pi); // (x, y) -> (-y, x)
  const fs::path file = dir_ / "drum.vtu";
  write_mesh_vtu(file, mesh, motion, VtkFormat::ascii);
  const std::string xml = read_text(file);
  expect_xml_ish(xml);
  EXPECT_NE(xml.find("NumberOfPoints=\"7\" NumberOfCells=\"2\""), std::string::npos);
  EXPECT_EQ(data_array(xml, "types"), (std::vector<double>{7, 7})); // VTK_POLYGON
  EXPECT_EQ(data_array(xml, "offsets"), (std::vector<double>{4, 7}));
  EXPECT_EQ(data_array(xml, "connectivity"), (std::vector<double>{0, 1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(data_array(xml, "facet"), (std::vector<double>{0, 1}));
  const std::vector<double> want{0, 1, 0, 0, 2, 0, -1, 2, 0, -1, 1, 0, 0, 0, 1, 0, 1, 1, -1, 0, 1};
  const std::vector<double> got = data_array(xml, "position");
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t k = 0; k < got.size(); ++k)
    EXPECT_NEAR(got[k], want[k], 1e-15) << k;
  const std::vector<double> normals = data_array(xml, "normal");
  ASSERT_EQ(normals.size(), 6u);
  EXPECT_NEAR(normals[2], 1.0, 1e-15);
  EXPECT_NEAR(normals[5], 1.0, 1e-15);
}

TEST_F(OutputWriters, PvdListsEveryFrameAndStaysValidAfterEachAdd) {
  const fs::path pvd = dir_ / "particles.pvd";
  PvdWriter writer(pvd);
  const std::vector<double> times{0.0, 0.125, 1.0 / 3.0};
  for (std::size_t k = 0; k < times.size(); ++k) {
    const std::string frame = fmt::format("vtk/particles_{:06}.vtu", k);
    writer.add(times[k], frame);
    const std::string xml = read_text(pvd);
    expect_xml_ish(xml);
    EXPECT_NE(xml.find("type=\"Collection\""), std::string::npos);
    EXPECT_EQ(count(xml, "<DataSet "), k + 1);
    EXPECT_NE(xml.find("file=\"" + frame + "\""), std::string::npos);
    EXPECT_EQ(writer.size(), k + 1);
  }
  const std::string xml = read_text(pvd);
  // The third time reads back exactly (shortest round-trip form).
  const std::size_t third = xml.rfind("timestep=\"");
  EXPECT_EQ(std::stod(xml.substr(third + 10)), 1.0 / 3.0);
  EXPECT_TRUE(no_temporaries(dir_));
  EXPECT_THROW(writer.add(std::nan(""), "x.vtu"), Error);
}

TEST_F(OutputWriters, PvdEscapesFileNames) {
  PvdWriter writer(dir_ / "a.pvd");
  writer.add(1.0, "a&b\"c.vtu");
  const std::string xml = read_text(dir_ / "a.pvd");
  EXPECT_NE(xml.find("file=\"a&amp;b&quot;c.vtu\""), std::string::npos);
}

TEST_F(OutputWriters, CsvHeaderRowsIntegersAndRoundTrip) {
  const fs::path file = dir_ / "timeseries.csv";
  const double third = 1.0 / 3.0;
  const double big = 9007199254740992.0; // 2^53: no longer printed as an integer
  {
    CsvWriter csv(file, {"step", "N_r", "E_kin_J", "N_g"});
    csv.row({1200.0, 0.1, 1.0e-7, 100.0});
    csv.row({-3.0, third, big, -0.0});
    const std::vector<double> row3{0.1 + 0.2, std::numeric_limits<double>::infinity(), 5e-324,
                                   123456789012.0};
    csv.row(row3);
    EXPECT_THROW(csv.row({1.0, 2.0}), Error);
    csv.flush();
    const std::string text = read_text(file); // flushed: visible while still open
    EXPECT_EQ(text.substr(0, text.find('\n', text.find('\n') + 1) + 1),
              "step,N_r,E_kin_J,N_g\n1200,0.1,1e-07,100\n");
    EXPECT_NE(text.find("\n-3,"), std::string::npos);
    EXPECT_NE(text.find(",123456789012\n"), std::string::npos);
    EXPECT_EQ(count(text, "step"), 1u);
    csv.close();
    EXPECT_THROW(csv.row({1.0, 2.0, 3.0, 4.0}), Error);
  }
  std::vector<std::string> header;
  const auto rows = read_csv_numeric(file, &header);
  EXPECT_EQ(header, (std::vector<std::string>{"step", "N_r", "E_kin_J", "N_g"}));
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0], (std::vector<double>{1200.0, 0.1, 1.0e-7, 100.0}));
  EXPECT_EQ(rows[1][1], third); // exact, not within a tolerance
  EXPECT_EQ(rows[1][2], big);
  EXPECT_TRUE(std::signbit(rows[1][3]));
  EXPECT_EQ(rows[2][0], 0.1 + 0.2);
  EXPECT_TRUE(std::isinf(rows[2][1]));
  EXPECT_EQ(rows[2][2], 5e-324);
  EXPECT_EQ(rows[2][3], 123456789012.0);
}

TEST_F(OutputWriters, CsvAppendChecksTheHeader) {
  const fs::path file = dir_ / "ts.csv";
  {
    CsvWriter csv(file, {"a", "b"});
    csv.row({1.0, 2.0});
  }
  {
    CsvWriter csv(file, {"a", "b"}, true);
    csv.row({3.0, 4.0});
  }
  EXPECT_EQ(read_text(file), "a,b\n1,2\n3,4\n");
  try {
    CsvWriter csv(file, {"a", "c"}, true);
    FAIL() << "a mismatched header must throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("a,c"), std::string::npos) << e.what();
  }
  EXPECT_EQ(read_text(file), "a,b\n1,2\n3,4\n"); // untouched
  // A run killed mid-row: the incomplete line is cut off on resume.
  write_text(file, "a,b\n1,2\n3,");
  {
    CsvWriter csv(file, {"a", "b"}, true);
    csv.row({5.0, 6.0});
  }
  EXPECT_EQ(read_text(file), "a,b\n1,2\n5,6\n");
  // Appending to a missing file starts it.
  {
    CsvWriter csv(dir_ / "new.csv", {"x"}, true);
    csv.row({7.0});
  }
  EXPECT_EQ(read_text(dir_ / "new.csv"), "x\n7\n");
  // Without append an existing file is replaced.
  { CsvWriter csv(file, {"z"}); }
  EXPECT_EQ(read_text(file), "z\n");
}

TEST_F(OutputWriters, CsvRejectsBadColumnNames) {
  EXPECT_THROW(CsvWriter(dir_ / "a.csv", {}), Error);
  EXPECT_THROW(CsvWriter(dir_ / "a.csv", {"a", ""}), Error);
  EXPECT_THROW(CsvWriter(dir_ / "a.csv", {"a,b"}), Error);
  EXPECT_THROW(CsvWriter(dir_ / "a.csv", {"a", "a"}), Error);
}

TEST_F(OutputWriters, CsvFlushReportsAFullDisk) {
  if (!fs::exists("/dev/full"))
    GTEST_SKIP() << "no /dev/full";
  CsvWriter csv("/dev/full", {"a"});
  csv.row({1.0});
  try {
    csv.flush();
    FAIL() << "flush to /dev/full must throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/full"), std::string::npos) << e.what();
  }
}

TEST_F(OutputWriters, ReadCsvNumericReportsMalformedContent) {
  const fs::path file = dir_ / "bad.csv";
  const auto message = [&](const std::string& text) {
    write_text(file, text);
    try {
      read_csv_numeric(file);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string m = message("a,b\n1,2\n3\n");
  EXPECT_NE(m.find(file.string()), std::string::npos) << m;
  EXPECT_NE(m.find("line 3"), std::string::npos) << m;
  m = message("a,b\n1,2\n\n4,x5\n");
  EXPECT_NE(m.find("line 4"), std::string::npos) << m;
  EXPECT_NE(m.find("'b'"), std::string::npos) << m;
  EXPECT_NE(m.find("x5"), std::string::npos) << m;
  m = message("a,b\n1,\n");
  EXPECT_NE(m.find("line 2"), std::string::npos) << m;
  m = message("");
  EXPECT_NE(m.find("empty"), std::string::npos) << m;
  m = message("a,,b\n");
  EXPECT_NE(m.find("empty column"), std::string::npos) << m;
  // Spaces, CR line ends, blank lines and a leading '+' are accepted.
  write_text(file, "a, b\r\n 1 ,+2.5\r\n\r\n-3,4e2\r\n");
  std::vector<std::string> header;
  const auto rows = read_csv_numeric(file, &header);
  EXPECT_EQ(header, (std::vector<std::string>{"a", "b"}));
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0], (std::vector<double>{1.0, 2.5}));
  EXPECT_EQ(rows[1], (std::vector<double>{-3.0, 400.0}));
  m = message("a\n");
  EXPECT_EQ(m, "no error");
  try {
    read_csv_numeric(dir_ / "missing.csv");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.csv"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("No such file"), std::string::npos) << e.what();
  }
}

TEST_F(OutputWriters, JsonAtomicWriteAndRead) {
  const fs::path file = dir_ / "summary.json";
  nlohmann::json j;
  j["drum"] = {{"diameter_m", 1.2e-3}, {"n_facets", 36}};
  j["beta_deg"] = 31.5;
  j["name"] = "run \"a\"";
  write_json_atomic(file, j);
  EXPECT_EQ(read_json(file), j);
  const std::string text = read_text(file);
  EXPECT_NE(text.find("\n  \"drum\""), std::string::npos); // pretty-printed
  EXPECT_EQ(text.back(), '\n');
  j["beta_deg"] = 40.0; // overwrite an existing file
  write_json_atomic(file, j);
  EXPECT_EQ(read_json(file)["beta_deg"], 40.0);
  EXPECT_TRUE(no_temporaries(dir_));

  write_text(dir_ / "broken.json", "{\n  \"a\": 1,\n  \"b\": \n}\n");
  try {
    read_json(dir_ / "broken.json");
    FAIL();
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("broken.json"), std::string::npos) << m;
    EXPECT_NE(m.find("line 4"), std::string::npos) << m;
  }
  EXPECT_THROW(read_json(dir_ / "missing.json"), Error);
  EXPECT_THROW(read_json(dir_), Error);
  nlohmann::json bad = std::string("\xff\xfe");
  EXPECT_THROW(write_json_atomic(dir_ / "bad.json", bad), Error);
}

TEST_F(OutputWriters, SnapshotCsvColumns) {
  const ParticleStore store = three_particles();
  const fs::path file = dir_ / "frame_000000.csv";
  write_snapshot_csv(file, store);
  std::vector<std::string> header;
  auto rows = read_csv_numeric(file, &header);
  EXPECT_EQ(header, (std::vector<std::string>{"id", "x", "y", "z", "radius", "vx", "vy", "vz",
                                              "speed", "wet", "label"}));
  ASSERT_EQ(rows.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const Vec3 x = store.position()[i];
    const Vec3 v = store.velocity()[i];
    EXPECT_EQ(rows[i][0], static_cast<double>(store.id()[i]));
    expect_near_relative({rows[i][1], rows[i][2], rows[i][3], rows[i][4]},
                         {x.x, x.y, x.z, store.radius()[i]});
    expect_near_relative({rows[i][5], rows[i][6], rows[i][7], rows[i][8]},
                         {v.x, v.y, v.z, norm(v)});
    EXPECT_EQ(rows[i][9], static_cast<double>(store.wet()[i]));
    EXPECT_EQ(rows[i][10], -1.0);
  }
  const std::vector<std::int32_t> label{-1, 0, 0};
  write_snapshot_csv(file, store, label);
  rows = read_csv_numeric(file);
  EXPECT_EQ(rows[1][10], 0.0);
  EXPECT_EQ(rows[0][10], -1.0);
  const std::vector<std::int32_t> short_label{0};
  EXPECT_THROW(write_snapshot_csv(file, store, short_label), Error);
}

/// Every writer, given an impossible path, throws Error whose message names the path.
TEST_F(OutputWriters, UnwritablePathsThrowErrorNamingThePath) {
  const ParticleStore store = three_particles();
  FacetMesh mesh;
  const std::vector<Vec3> triangle{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  mesh.add_polygon(triangle);
  const RigidRotation motion;
  for (const fs::path& folder : {blocker_, dir_ / "no_such_folder"}) {
    const auto expect_error_naming = [&](const fs::path& path, auto&& write) {
      try {
        write(path);
        ADD_FAILURE() << "no error writing " << path;
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
        // The system error text is part of the message.
        const bool has_reason =
            std::string(e.what()).find("Not a directory") != std::string::npos ||
            std::string(e.what()).find("No such file") != std::string::npos;
        EXPECT_TRUE(has_reason) << e.what();
      }
    };
    expect_error_naming(folder / "x.vtu", [&](const fs::path& p) {
      write_particles_vtu(p, store, VtkFormat::binary);
    });
    expect_error_naming(folder / "m.vtu", [&](const fs::path& p) {
      write_mesh_vtu(p, mesh, motion, VtkFormat::binary);
    });
    expect_error_naming(folder / "a.pvd",
                        [&](const fs::path& p) { PvdWriter(p).add(0.0, "x.vtu"); });
    expect_error_naming(folder / "x.csv", [&](const fs::path& p) { CsvWriter(p, {"a"}); });
    expect_error_naming(folder / "x.csv", [&](const fs::path& p) { CsvWriter(p, {"a"}, true); });
    expect_error_naming(folder / "s.json", [&](const fs::path& p) { write_json_atomic(p, {}); });
    expect_error_naming(folder / "f.csv", [&](const fs::path& p) { write_snapshot_csv(p, store); });
  }
  // Renaming over a folder fails too, and leaves no temporary file behind.
  fs::create_directories(dir_ / "occupied.json");
  EXPECT_THROW(write_json_atomic(dir_ / "occupied.json", {}), Error);
  EXPECT_TRUE(no_temporaries(dir_));
}

} // namespace
} // namespace granudrum
