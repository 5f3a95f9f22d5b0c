//! Our candump reader and writer against the `socketcan` crate's independent candump parser.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test and tool code: a panic is a failed check

use dbc::candump::{CandumpReader, CandumpWriter};
use dbc::{CanFrame, CanId};
use socketcan::{EmbeddedFrame as _, Frame as _};

fn frames(n: usize) -> Vec<(u64, CanFrame)> {
    let mut x = 0x1234_5678_9ABC_DEF1u64;
    let mut t = 1_700_000_000_000_000_000u64;
    (0..n)
        .map(|k| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let len = (x % 9) as usize;
            let id = if k % 4 == 0 {
                CanId::extended((x >> 3) as u32 & 0x1FFF_FFFF).unwrap()
            } else {
                CanId::standard((x >> 30) as u16 & 0x7FF).unwrap()
            };
            t += 1000 * (x >> 50);
            (t, CanFrame::new(id, &x.to_be_bytes()[..len]).unwrap())
        })
        .collect()
}

#[test]
fn socketcan_parses_what_we_write_and_prints_the_same_lines() {
    let input = frames(20_000);
    let mut w = CandumpWriter::new(Vec::new());
    for (t, f) in &input {
        w.write(*t, "vcan0", f).unwrap();
    }
    let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
    let mut theirs = socketcan::dump::Reader::from_reader(text.as_bytes());
    for ((t, f), line) in input.iter().zip(text.lines()) {
        let rec = theirs.next_record().unwrap().expect("a record per line");
        assert_eq!(rec.t_us, t / 1000);
        assert_eq!(rec.device, "vcan0");
        let socketcan::CanAnyFrame::Normal(sf) = rec.frame else { panic!("not a classic frame: {line}") };
        assert_eq!(sf.raw_id(), f.id().raw());
        assert_eq!(sf.is_extended(), f.id().is_extended());
        assert_eq!(sf.data(), f.data());
        // The socketcan crate's Display reproduces a candump line byte for byte.
        assert_eq!(rec.to_string(), line);
    }
    assert!(theirs.next_record().unwrap().is_none());
}

#[test]
fn we_parse_what_socketcan_prints() {
    let input = frames(2_000);
    let mut text = String::new();
    for (t, f) in &input {
        let sf = if f.id().is_extended() {
            socketcan::CanFrame::new(socketcan::ExtendedId::new(f.id().raw()).unwrap(), f.data()).unwrap()
        } else {
            socketcan::CanFrame::new(socketcan::StandardId::new(f.id().raw() as u16).unwrap(), f.data()).unwrap()
        };
        let rec =
            socketcan::dump::CanDumpRecord { t_us: t / 1000, device: "can1".into(), frame: sf.into(), direction: None };
        text.push_str(&rec.to_string());
        text.push('\n');
    }
    let mut r = CandumpReader::new(text.as_bytes(), "socketcan-printed");
    for (t, f) in &input {
        let rec = r.next().unwrap().unwrap();
        assert_eq!((rec.t_ns, rec.iface, rec.frame), (t / 1000 * 1000, "can1", *f));
    }
    assert!(r.next().is_none());
}
