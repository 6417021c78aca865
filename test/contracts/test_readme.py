"""The README's parameter tables are generated from the schemas and must be current."""

from pathlib import Path

from quad_gpebo_control.cli import parameter_table

README = Path(__file__).resolve().parents[2] / "README.md"


def test_readme_parameter_tables_are_current():
    text = README.read_text()
    start = text.index("<!-- PARAMETER TABLE")
    block = text[text.index("-->", start) + 3:text.index("<!-- END PARAMETER TABLE -->")]
    assert block.strip() == parameter_table().strip(), "run: quad-gpebo params, and paste into README.md"
