"""Tables as a report's reader sees them (armtrack.reports.reader_tables)."""

import pandas as pd

from armtrack.reports.reader_tables import HEADINGS, for_reader


def test_agreement_columns_read_as_words_without_row_numbers():
    table = pd.DataFrame({"test": ["reaching"], "loa_low": [-0.0123456], "loa_high": [0.01],
                          "p_wilcoxon_subjects": [0.125]}, index=[7])
    html = for_reader(table).to_html()
    assert "limits of agreement, low" in html and "Wilcoxon p (subject means)" in html
    assert "loa_low" not in html and ">7<" not in html  # no program names, no row number
    assert "-0.0123" in html and "-0.01234" not in html  # four decimals


def test_every_heading_renames_a_column_the_validation_tables_have():
    from armtrack.validation.agreement import AGREEMENT_COLUMNS, STUDY_COLUMNS
    from armtrack.validation.ranges import RANGE_COLUMNS

    assert set(HEADINGS) <= set(AGREEMENT_COLUMNS) | set(STUDY_COLUMNS) | set(RANGE_COLUMNS)


def test_a_missing_value_reads_as_a_dash():
    html = for_reader(pd.DataFrame({"difference": [1.5, float("nan")]})).to_html()
    assert "—" in html and "nan" not in html.lower()


def test_the_joint_centres_read_as_they_were_made():
    from armtrack.reports.reader_tables import joint_centres_line
    from armtrack.validation.joint_centres import ACROMION_OFFSET, EPICONDYLE_OFFSET

    direct = {"direct": {"wrist": "RS+US", "elbow": "LE+ME", "shoulder": "AC"}}
    assert joint_centres_line(direct) == ("joint centres straight from the markers (wrist "
                                          "RS+US, elbow LE+ME, shoulder AC; A+B: their "
                                          "midpoint)")
    for shoulder, words in (("acromion", "the acromion marker's offset"),
                            ("functional", "a sphere fit to the humerus markers")):
        model = {"shoulder": shoulder, "epicondyle_offset_m": EPICONDYLE_OFFSET,
                 "acromion_offset_m": ACROMION_OFFSET.tolist(), "arm": "right"}
        line = joint_centres_line(model)
        assert "the elbow 3 cm medial of the lateral epicondyle" in line and words in line
