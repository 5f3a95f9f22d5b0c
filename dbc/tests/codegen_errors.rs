//! A malformed DBC fails the build naming the line: the generator's error paths, driven with
//! broken copies of `railrig.dbc`.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and tool code: a panic is a failed check

#[path = "../codegen.rs"]
#[allow(dead_code)]
mod codegen;

const DBC: &str = include_str!("../railrig.dbc");

fn broken(replace: &str, by: &str) -> String {
    assert!(DBC.contains(replace), "fixture text not found: {replace}");
    let text = DBC.replacen(replace, by, 1);
    codegen::generate(&text).expect_err("must be rejected")
}

fn line_of(needle: &str) -> usize {
    DBC.lines().position(|l| l.contains(needle)).unwrap() + 1
}

#[test]
fn the_real_dbc_generates() {
    let code = codegen::generate(DBC).unwrap();
    assert!(code.contains("pub struct SensorFront"));
}

#[test]
fn syntax_error_names_the_line() {
    let sg = " SG_ bogie_accel_front_mps2 : 25|13@1- (0.004,0) [-16.38|16.38] \"m/s^2\" Rig";
    let e = broken(sg, " SG_ bogie_accel_front_mps2 : 25|13@1- (0.004,0 [-16.38|16.38] \"m/s^2\" Rig");
    assert!(e.starts_with(&format!("{}: syntax error", line_of(sg))), "{e}");
}

#[test]
fn semantic_errors_name_the_signal_line() {
    let sg = " SG_ roll_stroke_front_m : 51|13@1-";
    let cases = [
        (" SG_ roll_stroke_front_m : 51|13@1-", " SG_ roll_stroke_front_m : 52|13@1-", "past the end of the frame"),
        (" SG_ roll_stroke_front_m : 51|13@1-", " SG_ roll_stroke_front_m : 40|13@1-", "overlaps"),
        ("[-0.0819|0.0819] \"m\" Rig\n\nBO_ 257", "[-0.2|0.2] \"m\" Rig\n\nBO_ 257", "beyond its 13 bits"),
    ];
    for (from, to, want) in cases {
        let e = broken(from, to);
        assert!(e.starts_with(&format!("{}: signal SensorFront.roll_stroke_front_m", line_of(sg))), "{e}");
        assert!(e.contains(want), "{e}");
    }
}

#[test]
fn e2e_and_schedule_rules_are_enforced() {
    let e = broken("BA_ \"E2EDataID\" BO_ 257 4354;", "BA_ \"E2EDataID\" BO_ 257 4353;");
    assert!(e.contains("message SensorRear") && e.contains("not unique"), "{e}");
    let e = broken("BA_ \"GenMsgCycleTime\" BO_ 272 1;", "BA_ \"GenMsgCycleTime\" BO_ 272 0;");
    assert!(e.starts_with(&format!("{}: message DamperCommand", line_of("BO_ 272 "))), "{e}");
    assert!(e.contains("GenMsgCycleTime"), "{e}");
    let e = broken(" SG_ e2e_counter : 8|4@1+ (1,0) [0|15] \"\" Rig", " SG_ e2e_counter : 8|3@1+ (1,0) [0|7] \"\" Rig");
    assert!(e.contains("e2e_counter must be 8|4@1+"), "{e}");
    let e = broken(" SG_ body_accel_front_mps2 :", " SG_ BodyAccelFront :");
    assert!(e.contains("snake_case"), "{e}");
}
