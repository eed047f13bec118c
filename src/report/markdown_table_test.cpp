#include "report/markdown_table.h"

#include <gtest/gtest.h>

#include <stdexcept>

namespace pgvar {
namespace {

using Align = MarkdownTable::Align;

TEST(MarkdownTable, CompactIsWhatTheCommittedDocsHold) {
  MarkdownTable t({{"N"}, {"variant", Align::kLeft}, {"total"}});
  t.AddRow({"4", "loo", "1.25"});
  t.AddRow({"16", "none", ""});
  EXPECT_EQ(t.Render(),
            "| N | variant | total |\n"
            "|---:|---|---:|\n"
            "| 4 | loo | 1.25 |\n"
            "| 16 | none |  |\n");
}

// Padded columns line up in a terminal; widths count characters, not UTF-8 bytes.
TEST(MarkdownTable, PaddedAlignsEveryColumnToItsWidestCell) {
  MarkdownTable t({{"param", Align::kLeft}, {"± se"}});
  t.AddRow({"theta[10]", "0.5"});
  t.AddRow({"w", "12.25"});
  EXPECT_EQ(t.Render(MarkdownTable::Layout::kPadded),
            "| param     |  ± se |\n"
            "|-----------|------:|\n"
            "| theta[10] |   0.5 |\n"
            "| w         | 12.25 |\n");
}

TEST(MarkdownTable, ARowOfTheWrongWidthIsRefused) {
  MarkdownTable t({{"a"}, {"b"}});
  EXPECT_THROW(t.AddRow({"1"}), std::invalid_argument);
}

}  // namespace
}  // namespace pgvar
