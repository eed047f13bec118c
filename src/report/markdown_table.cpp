#include "report/markdown_table.h"

#include <algorithm>
#include <stdexcept>

namespace pgvar {
namespace {

// Display width: the code points of UTF-8 text (every character pgvar prints is one column).
size_t Width(const std::string& s) {
  return static_cast<size_t>(std::count_if(
      s.begin(), s.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; }));
}

}  // namespace

MarkdownTable::MarkdownTable(std::vector<Column> columns) : columns_(std::move(columns)) {}

void MarkdownTable::AddRow(std::vector<std::string> cells) {
  if (cells.size() != columns_.size())
    throw std::invalid_argument("MarkdownTable::AddRow: " + std::to_string(cells.size()) +
                                " cells for " + std::to_string(columns_.size()) + " columns");
  rows_.push_back(std::move(cells));
}

std::string MarkdownTable::Render(Layout layout) const {
  const bool padded = layout == Layout::kPadded;
  std::vector<size_t> width(columns_.size(), 0);
  if (padded)
    for (size_t c = 0; c < columns_.size(); ++c) {
      width[c] = std::max<size_t>(Width(columns_[c].name), 3);
      for (const auto& row : rows_) width[c] = std::max(width[c], Width(row[c]));
    }
  auto cell = [&](const std::string& text, size_t c) {
    const size_t pad = padded && width[c] > Width(text) ? width[c] - Width(text) : 0;
    const bool right = columns_[c].align == Align::kRight;
    std::string out(1, ' ');
    if (right) out.append(pad, ' ');
    out += text;
    if (!right) out.append(pad, ' ');
    return out += " |";
  };
  std::string out = "|";
  for (size_t c = 0; c < columns_.size(); ++c) out += cell(columns_[c].name, c);
  out += "\n|";
  for (size_t c = 0; c < columns_.size(); ++c) {
    const bool right = columns_[c].align == Align::kRight;
    // Compact: "---:" / "---"; padded: dashes across the cell and its two spaces.
    const size_t dashes = padded ? width[c] + 2 - (right ? 1 : 0) : 3;
    out += std::string(dashes, '-') + (right ? ":|" : "|");
  }
  out += "\n";
  for (const auto& row : rows_) {
    out += "|";
    for (size_t c = 0; c < columns_.size(); ++c) out += cell(row[c], c);
    out += "\n";
  }
  return out;
}

}  // namespace pgvar
