// Whether the user asked for silence (`pgvar sweep --quiet`): notices on stderr (which file was
// read or written, progress) and the table on stdout are skipped; warnings and errors never are.
#pragma once

namespace pgvar {

bool Quiet();
void SetQuiet(bool quiet);

}  // namespace pgvar
