//! Every message of the DBC round-trips at its signals' minimum, maximum and random values,
//! through both the run-time codec and the generated typed API.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and tool code: a panic is a failed check

use dbc::codec::{self, MessageSpec, SignalSpec};
use dbc::{CanFrame, DecodeError, MESSAGES, Message};

/// xorshift64*: deterministic test randomness without a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn raw_in(&mut self, s: &SignalSpec) -> i64 {
        let span = (s.raw_max - s.raw_min) as u64 + 1;
        s.raw_min + (self.next() % span) as i64
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn is_e2e(s: &SignalSpec) -> bool {
    s.name == "e2e_crc" || s.name == "e2e_counter"
}

/// Encodes raw values through the physical path and checks everything that comes back.
fn check_raw_vector(spec: &'static MessageSpec, raws: &[i64]) {
    let phys: Vec<f64> = spec.signals.iter().zip(raws).map(|(s, &r)| codec::raw_to_physical(s, r)).collect();
    let frame = codec::encode_physical(spec, &phys).unwrap_or_else(|e| panic!("{}: {e} for {phys:?}", spec.name));
    assert_eq!(frame.len(), usize::from(spec.len));
    for (s, &r) in spec.signals.iter().zip(raws) {
        assert_eq!(codec::get_raw(s, frame.padded()), r, "{}.{}", spec.name, s.name);
    }
    let mut back = vec![0.0; phys.len()];
    codec::decode_physical(spec, &frame, &mut back).unwrap();
    assert_eq!(back, phys, "{}", spec.name);

    // The typed API decodes the same frame and re-encodes it to the same bytes (E2E zeroed).
    let typed = Message::decode(&frame).unwrap_or_else(|e| panic!("{}: {e}", spec.name));
    assert_eq!(typed.spec().name, spec.name);
    let again = typed.encode().unwrap();
    let mut expected = *frame.padded();
    for s in spec.signals.iter().filter(|s| is_e2e(s)) {
        codec::set_raw(s, &mut expected, 0).unwrap();
    }
    assert_eq!(again.padded(), &expected, "{}: typed re-encode", spec.name);
}

#[test]
fn every_message_at_min_and_max() {
    for spec in MESSAGES {
        let mins: Vec<i64> = spec.signals.iter().map(|s| s.raw_min).collect();
        let maxs: Vec<i64> = spec.signals.iter().map(|s| s.raw_max).collect();
        check_raw_vector(spec, &mins);
        check_raw_vector(spec, &maxs);
        // The DBC's physical min and max themselves encode to those raw values.
        for s in spec.signals {
            assert_eq!(codec::physical_to_raw(s, s.min).unwrap(), s.raw_min, "{}.{}", spec.name, s.name);
            assert_eq!(codec::physical_to_raw(s, s.max).unwrap(), s.raw_max, "{}.{}", spec.name, s.name);
        }
    }
}

#[test]
fn every_message_at_random_values() {
    let mut rng = Rng(0x5EED_0001);
    for spec in MESSAGES {
        for _ in 0..2000 {
            let raws: Vec<i64> = spec.signals.iter().map(|s| rng.raw_in(s)).collect();
            check_raw_vector(spec, &raws);
        }
    }
}

#[test]
fn off_grid_values_round_to_nearest_lsb() {
    let mut rng = Rng(42);
    for spec in MESSAGES {
        for s in spec.signals {
            for _ in 0..500 {
                let v = s.min + rng.unit() * (s.max - s.min);
                let raw = codec::physical_to_raw(s, v).unwrap();
                let back = codec::raw_to_physical(s, raw);
                assert!((back - v).abs() <= s.factor.abs() * 0.5 + 1e-12, "{}.{}: {v} -> {back}", spec.name, s.name);
            }
        }
    }
}

#[test]
fn out_of_range_values_are_errors_not_clamps() {
    let spec = dbc::message_by_name("SensorFront").unwrap();
    let s = spec.signal("body_accel_front_mps2").unwrap();
    assert!(codec::physical_to_raw(s, 4.2).is_err());
    assert!(codec::physical_to_raw(s, f64::INFINITY).is_err());
    let typed = dbc::SensorFront { body_accel_front_mps2: -5.0, ..Default::default() };
    let err = dbc::TypedMessage::encode(&typed).unwrap_err().to_string();
    assert!(err.contains("body_accel_front_mps2") && err.contains("-5"), "{err}");
}

#[test]
fn sna_and_bad_frames_decode_to_errors() {
    use dbc::TypedMessage;
    let spec = dbc::SensorRear::spec();
    let s = spec.signal("body_roll_rate_radps").unwrap();
    let mut data = *dbc::SensorRear::default().encode().unwrap().padded();
    codec::set_raw(s, &mut data, -4096).unwrap();
    let frame = CanFrame::from_padded(spec.id, spec.len, data).unwrap();
    let err = dbc::SensorRear::decode(&frame).unwrap_err();
    assert_eq!(
        err,
        DecodeError::OutOfRange {
            message: "SensorRear",
            signal: "body_roll_rate_radps",
            raw: -4096,
            meaning: Some("SNA")
        }
    );
    assert!(err.to_string().contains("(SNA)"));

    let short = CanFrame::new(spec.id, &data[..7]).unwrap();
    assert!(matches!(Message::decode(&short), Err(DecodeError::WrongLength { got: 7, expected: 8, .. })));
    let unknown = CanFrame::new(dbc::CanId::standard_const(0x7AB), &[]).unwrap();
    assert!(matches!(Message::decode(&unknown), Err(DecodeError::UnknownId(_))));

    // An enum signal with a raw value outside its table.
    let cmd = dbc::DamperCommand::spec();
    let mut data = [0u8; 8];
    codec::set_raw(cmd.signal("rig_mode").unwrap(), &mut data, 9).unwrap();
    let frame = CanFrame::from_padded(cmd.id, cmd.len, data).unwrap();
    assert!(matches!(Message::decode(&frame), Err(DecodeError::OutOfRange { signal: "rig_mode", raw: 9, .. })));
}

#[test]
fn typed_fields_are_si_and_enums() {
    use dbc::{DamperCommand, RigMode, TypedMessage};
    let cmd = DamperCommand { rig_mode: RigMode::Active, current_front_a: 1.234, current_rear_a: 0.0005 };
    let f = cmd.encode().unwrap();
    // 1.234 A -> raw 1234; 0.0005 A -> 0.5 LSB -> round half to even -> 0.
    let spec = DamperCommand::spec();
    assert_eq!(codec::get_raw(spec.signal("current_front_a").unwrap(), f.padded()), 1234);
    assert_eq!(codec::get_raw(spec.signal("current_rear_a").unwrap(), f.padded()), 0);
    assert_eq!(DamperCommand::decode(&f).unwrap().rig_mode, RigMode::Active);
}
