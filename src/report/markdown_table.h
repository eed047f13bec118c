// One markdown table, the way every table pgvar prints is laid out: a header row, an alignment
// row (right-aligned numbers, left-aligned names), then one row per AddRow, each cell already
// formatted by its writer. Render(kCompact) writes "| a | b |" as the committed docs hold it;
// Render(kPadded) pads every column to its widest cell, for a terminal.
#pragma once

#include <string>
#include <vector>

namespace pgvar {

class MarkdownTable {
 public:
  enum class Align { kLeft, kRight };
  enum class Layout { kCompact, kPadded };
  struct Column {
    std::string name;
    Align align = Align::kRight;
  };

  explicit MarkdownTable(std::vector<Column> columns);
  // REQUIRES: cells.size() == the number of columns (else std::invalid_argument).
  void AddRow(std::vector<std::string> cells);
  std::string Render(Layout layout = Layout::kCompact) const;

 private:
  std::vector<Column> columns_;
  std::vector<std::vector<std::string>> rows_;
};

}  // namespace pgvar
