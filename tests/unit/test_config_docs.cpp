// docs/config.md against the configuration schema (config_schema.hpp): every table of a section
// must list the schema's keys with their meaning, unit, default, allowed range and symbol.
#include "granudrum/io/config_schema.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace granudrum {
namespace {

// The comparison rules, one per column:
// - key: a section's table lists exactly the schema's keys of that section ([contact.wall] has
//   no table: the doc says it has [contact]'s keys);
// - meaning and symbol: equal to the schema's doc line and symbol (no symbol column: none);
// - unit: equal to the schema's unit as the doc writes it ("kg/m³", "N·s/m", "–" for none);
// - default: begins with the number the struct holds (exactly, read by strtod; "0.56 when ..."
//   may go on after a space), or equals the schema's text ("`\"seed\"`", "5e-4 d_min");
// - allowed: begins with the schema's range ("> 0", "[0, 90)", "integer ≥ 1", "boolean"), and
//   goes on, if at all, after ";", "," or a space with conditions on other keys.

using Table = std::map<std::string, std::map<std::string, std::string>>; // key -> column -> cell

std::string read_docs() {
  std::ifstream in(std::filesystem::path(GRANUDRUM_SOURCE_DIR) / "docs" / "config.md");
  EXPECT_TRUE(in) << "docs/config.md not found";
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(' ');
  const auto last = s.find_last_not_of(' ');
  return first == std::string::npos ? std::string{} : s.substr(first, last - first + 1);
}

// The cells of "| a | b \| c |": a backslash-escaped bar belongs to the cell.
std::vector<std::string> cells_of(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  for (std::size_t k = 1; k < line.size(); ++k) {
    if (line[k] == '\\' && k + 1 < line.size() && line[k + 1] == '|') {
      cell += '|';
      ++k;
    } else if (line[k] == '|') {
      cells.push_back(trim(cell));
      cell.clear();
    } else {
      cell += line[k];
    }
  }
  return cells;
}

// The first table under each "## [section]" heading.
std::map<std::string, Table> tables_of(const std::string& doc) {
  std::map<std::string, Table> tables;
  std::istringstream in(doc);
  std::string line, section;
  std::vector<std::string> header;
  bool done = true;
  while (std::getline(in, line)) {
    if (line.starts_with("## [")) {
      section = line.substr(4, line.find(']') - 4);
      header.clear();
      done = false;
    } else if (done || !line.starts_with("|")) {
      done = done || !header.empty(); // the table has ended
    } else if (header.empty()) {
      header = cells_of(line);
    } else if (!line.starts_with("| ---")) {
      const auto cells = cells_of(line);
      auto key = cells.empty() ? std::string{} : cells[0];
      std::erase(key, '`');
      for (std::size_t c = 0; c < cells.size() && c < header.size(); ++c) {
        tables[section][key][header[c]] = cells[c];
      }
    }
  }
  return tables;
}

// Whether `cell` is `start` followed by nothing or by text after one of `separators`.
bool starts_with_then(const std::string& cell, const std::string& start,
                      std::string_view separators) {
  return cell.starts_with(start) &&
         (cell.size() == start.size() || separators.find(cell[start.size()]) != cell.npos);
}

bool default_agrees(const schema::DocRow& row, const std::string& cell) {
  if (!row.default_number) {
    return cell == row.default_text;
  }
  char* end = nullptr;
  const double v = std::strtod(cell.c_str(), &end);
  return end != cell.c_str() && v == *row.default_number && (*end == '\0' || *end == ' ');
}

// Every disagreement, each naming section.key and the column.
std::vector<std::string> mismatches(const std::string& doc) {
  std::vector<std::string> out;
  const auto tables = tables_of(doc);
  std::map<std::string, std::set<std::string>> schema_keys;
  for (const auto& row : schema::doc_rows()) {
    schema_keys[row.section].insert(row.key);
    const std::string name = row.section + "." + row.key;
    const auto table = tables.find(row.section);
    if (table == tables.end() || !table->second.contains(row.key)) {
      out.push_back(name + ": missing from docs/config.md");
      continue;
    }
    const auto& cells = table->second.at(row.key);
    const auto cell = [&](const std::string& column) {
      const auto it = cells.find(column);
      return it == cells.end() ? std::string("(no column)") : it->second;
    };
    const auto check = [&](std::string_view column, bool agrees, const std::string& expected) {
      if (!agrees) {
        out.push_back(fmt::format("{}: {} is '{}', the schema says '{}'", name, column,
                                  cell(std::string(column)), expected));
      }
    };
    check("meaning", cell("meaning") == row.meaning, row.meaning);
    check("unit", cell("unit") == row.unit, row.unit);
    const std::string symbol = cells.contains("symbol") ? cell("symbol") : std::string{};
    check("symbol", symbol == row.symbol, row.symbol);
    check("default", default_agrees(row, cell("default")),
          row.default_number ? fmt::format("{}", *row.default_number) : row.default_text);
    check("allowed", starts_with_then(cell("allowed"), row.allowed, ";, "), row.allowed);
  }
  for (const auto& [section, table] : tables) {
    for (const auto& [key, cells] : table) {
      if (!schema_keys[section].contains(key)) {
        out.push_back(fmt::format("{}.{}: in docs/config.md but not in the schema", section, key));
      }
    }
  }
  return out;
}

// The doc with one occurrence of `from` replaced.
std::string edited(std::string doc, const std::string& from, const std::string& to) {
  const auto at = doc.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return at == std::string::npos ? doc : doc.replace(at, from.size(), to);
}

TEST(ConfigDocs, TablesAgreeWithTheSchema) {
  const auto found = mismatches(read_docs());
  for (const auto& m : found) {
    ADD_FAILURE() << m;
  }
  EXPECT_GE(schema::doc_rows().size(), 60u);
}

TEST(ConfigDocs, EachKindOfDisagreementIsFound) {
  const std::string doc = read_docs();
  // Each edit of a copy of the doc must be found, and nothing else.
  const auto expect_found = [](const std::string& text, std::vector<std::string> parts) {
    const auto found = mismatches(text);
    ASSERT_EQ(found.size(), parts.size()) << parts.front();
    for (std::size_t k = 0; k < parts.size(); ++k) {
      EXPECT_NE(found[k].find(parts[k]), std::string::npos) << found[k];
    }
  };
  expect_found(edited(doc, "| kg/m³ | 3500 |", "| kg/m³ | 3600 |"),
               {"particles.density_kg_m3: default is '3600'"});
  expect_found(edited(doc, "| s | 1e-7 |", "| s | 1e-6 |"), {"run.dt_s: default"});
  expect_found(edited(doc, "| 0.56 when", "| 0.5 when"), {"drum.fill_level: default"});
  expect_found(edited(doc, "| `\"global\"` |", "| `\"local\"` |"),
               {"liquid.distribution: default"});
  expect_found(edited(doc, "| ° | 4 | [0, 90) |", "| ° | 4 | [0, 90] |"),
               {"liquid.contact_angle_deg: allowed"});
  expect_found(edited(doc, "| integer 3 … 1000000 |", "| integer ≥ 3 |"),
               {"drum.n_facets: allowed"});
  expect_found(edited(doc, "| 0.4 | (0, 2],", "| 0.4 | (0, 2),"),
               {"spray.width_over_radius: allowed"});
  expect_found(edited(doc, "| particle density | kg/m³ |", "| particle density | kg/m^3 |"),
               {"particles.density_kg_m3: unit"});
  expect_found(edited(doc, "| Coulomb friction coefficient |", "| friction coefficient |"),
               {"contact.friction: meaning"});
  expect_found(edited(doc, "| ω |", "| w |"), {"drum.omega_rad_s: symbol"});
  expect_found(edited(doc, "| `threads` |", "| `thread` |"),
               {"run.threads: missing", "run.thread: in docs/config.md but not in the schema"});
}

} // namespace
} // namespace granudrum
