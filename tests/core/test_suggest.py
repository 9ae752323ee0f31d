"""cosim.suggest: the name a user probably meant, and a short list of the valid ones."""
from cosim.suggest import close_matches, unknown

PARAMS = ["T_sw", "T_st", "D", "K_1_2", "K_2_1", "K_3_4", "K_4_3", "ramp_time", "swing_height", "hip_height",
          "x_offset", "descent_rate", "debounce_time", "arm_fraction"]


def test_a_typo_names_the_parameter_meant():
    msg = unknown("parameter", "T_stt", PARAMS)
    assert "did you mean 'T_st'?" in msg
    assert msg.count(",") <= 8 and "(6 more)" in msg  # 8 of the 14 shown, closest first
    assert msg.index("'T_st'") < msg.index("valid:")


def test_case_slips_and_near_misses():
    assert close_matches("t_sw", PARAMS)[0] == "T_sw"
    assert close_matches("swing_hight", PARAMS) == ["swing_height"]
    assert close_matches("zzz", PARAMS) == []
    assert "did you mean" not in unknown("parameter", "zzz", PARAMS)
    assert unknown("field", "x", []) == "unknown field 'x' (there are none)"
