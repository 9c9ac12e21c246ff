"""The ctypes samples are the byte-layout tables of docs/ipc.md (the Python twin of
`cdpr_ipc::samples::the_byte_layout_tables_in_docs_ipc_md_are_the_types`).

Run from the repository: `python -m unittest discover -s python/tests -t python` (plain
unittest, no extra dependency; pytest also collects it)."""

import ctypes
import pathlib
import re
import sys
import unittest

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from cdpr_ipc import samples  # noqa: E402

DOC = HERE.parent.parent / "docs" / "ipc.md"
HEADING = re.compile(r"^### `(\w+)` \(`([^`]+)`\): (\d+) bytes\s*$")

#: ctypes element type -> the doc's type cell
SCALARS = {ctypes.c_uint64: "u64", ctypes.c_double: "f64", ctypes.c_uint8: "u8"}


def documented(text):
    """{struct name: (type name, size, [(field, offset, size, type cell)])} for every
    "### `X` (`type name`): N bytes" section."""
    out = {}
    lines = text.splitlines()
    for i, line in enumerate(lines):
        m = HEADING.match(line)
        if not m:
            continue
        rows = []
        j = i + 1
        while j < len(lines) and not lines[j].startswith("| offset"):
            j += 1
        j += 2  # header and separator
        while j < len(lines) and lines[j].startswith("|"):
            cells = [c.strip() for c in lines[j].strip().strip("|").split("|")]
            rows.append((cells[2].strip("`"), int(cells[0]), int(cells[1]), cells[3]))
            j += 1
        out[m.group(1)] = (m.group(2), int(m.group(3)), rows)
    return out


def type_cell(t):
    """The doc's type cell for a ctypes field type: u64, f64, [f64; 3], [FaultSlot; 16]."""
    if t in SCALARS:
        return SCALARS[t]
    if issubclass(t, ctypes.Array):
        inner = SCALARS.get(t._type_, t._type_.__name__)
        return f"[{inner}; {t._length_}]"
    return t.__name__


def actual(t):
    return [
        (name, getattr(t, name).offset, getattr(t, name).size, type_cell(ft))
        for name, ft in t._fields_
    ]


class LayoutTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.doc = documented(DOC.read_text(encoding="utf-8"))

    def test_every_documented_layout_has_a_type_and_back(self):
        self.assertEqual(sorted(self.doc), sorted(samples.ALL))

    def test_the_tables_in_docs_ipc_md_are_the_types(self):
        for name, t in samples.ALL.items():
            with self.subTest(name):
                self.assertIn(name, self.doc, f"docs/ipc.md has no layout table for {name}")
                type_name, size, rows = self.doc[name]
                self.assertEqual(actual(t), rows, f"{name}: (field, offset, size, type)")
                self.assertEqual(ctypes.sizeof(t), size, f"{name}: size")
                self.assertEqual(t.type_name(), type_name, f"{name}: type name")
                self.assertEqual(ctypes.alignment(t), 8, f"{name}: alignment")
                # No padding: the fields fill the sample end to end.
                self.assertEqual(sum(r[2] for r in rows), size, f"{name}: padding")

    def test_iceoryx2_sees_the_rust_type_names(self):
        import iceoryx2

        for name, t in samples.ALL.items():
            with self.subTest(name):
                self.assertEqual(iceoryx2.get_type_name(t), t.type_name())

    def test_the_services_table_names_the_same_type_versions(self):
        text = DOC.read_text(encoding="utf-8")
        for name, t in samples.ALL.items():
            if name == "FaultSlot":
                continue
            with self.subTest(name):
                self.assertIn(f"`{name}` (`{t.type_name()}`)", text.split("## Samples")[0])

    def test_constants(self):
        self.assertEqual(
            (samples.STATE_END, samples.STATE_BRAKED, samples.TENSION_OK, samples.TENSION_NO_COMMAND),
            (1, 2, 0, 1),
        )


if __name__ == "__main__":
    unittest.main()
