//! The DBC-to-Rust generator, shared by `build.rs` and the generator's own tests
//! (`tests/codegen_errors.rs`). Errors start with the 1-based DBC line they refer to.

use std::collections::{BTreeMap, HashSet};
use std::fmt::Write as _;

use can_dbc::{AttributeValue, ByteOrder, Dbc, MessageId, MultiplexIndicator, ValueType};

/// What the generator knows about one signal after validation.
struct Sig {
    name: String,
    start_bit: u64,
    size: u64,
    big_endian: bool,
    signed: bool,
    factor: f64,
    offset: f64,
    min: f64,
    max: f64,
    raw_min: i64,
    raw_max: i64,
    unit: String,
    comment: String,
    choices: Vec<(i64, String)>,
    kind: FieldKind,
}

#[derive(Clone, PartialEq)]
enum FieldKind {
    E2eCrc,
    E2eCounter,
    Bool,
    Int(&'static str),
    Enum(String),
    Float,
}

struct Msg {
    name: String,
    id: u32,
    extended: bool,
    len: u64,
    sender: String,
    comment: String,
    cycle_time_ms: u64,
    data_id: Option<u64>,
    signals: Vec<Sig>,
}

/// 1-based line of the first line containing all of `needles`, after the line containing `after`.
fn line_of(text: &str, after: Option<&str>, needles: &[&str]) -> usize {
    let mut armed = after.is_none();
    for (i, line) in text.lines().enumerate() {
        if !armed {
            if let Some(a) = after
                && line.contains(a)
            {
                armed = true;
            }
            continue;
        }
        if needles.iter().all(|n| line.contains(n)) {
            return i + 1;
        }
    }
    0
}

fn num(v: &can_dbc::NumericValue) -> f64 {
    match *v {
        can_dbc::NumericValue::Uint(u) => u as f64,
        can_dbc::NumericValue::Int(i) => i as f64,
        can_dbc::NumericValue::Double(d) => d,
    }
}

fn attr_int(v: Option<&AttributeValue>) -> Option<u64> {
    match v? {
        AttributeValue::Uint(u) => Some(*u),
        AttributeValue::Int(i) if *i >= 0 => Some(*i as u64),
        AttributeValue::Double(d) if *d >= 0.0 && d.fract() == 0.0 => Some(*d as u64),
        _ => None,
    }
}

fn is_ident(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic()) && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn camel(s: &str) -> String {
    s.split(['_', ' ', '-'])
        .filter(|p| !p.is_empty())
        .map(|p| {
            let mut cs = p.chars();
            match cs.next() {
                Some(f) => f.to_ascii_uppercase().to_string() + cs.as_str(),
                None => String::new(),
            }
        })
        .collect()
}

/// Bit positions a signal occupies, as a mask over the frame read as a little-endian u64 of
/// bytes 0..8 (byte k holds bits 8k..8k+7). Motorola signals are walked bit by bit.
fn occupied_bits(s: &Sig) -> Result<u64, String> {
    let mut mask = 0u64;
    if s.big_endian {
        // Walk from the MSB at start_bit in DBC "sawtooth" numbering.
        let mut bit = s.start_bit as i64;
        for _ in 0..s.size {
            if !(0..64).contains(&bit) {
                return Err("runs past the end of the frame".into());
            }
            mask |= 1 << bit;
            bit = if bit % 8 == 0 { bit + 15 } else { bit - 1 };
        }
    } else {
        if s.start_bit + s.size > 64 {
            return Err("runs past the end of the frame".into());
        }
        for b in s.start_bit..s.start_bit + s.size {
            mask |= 1 << b;
        }
    }
    Ok(mask)
}

/// Generates `messages.rs` from DBC text, or says what is wrong and on which line.
pub fn generate(text: &str) -> Result<String, String> {
    let dbc = Dbc::try_from(text).map_err(|e| {
        // pest's message carries " --> LINE:COL"; lift the line to the front like a compiler does.
        let shown = e.to_string();
        let line = shown
            .split("--> ")
            .nth(1)
            .and_then(|rest| rest.split(':').next())
            .and_then(|l| l.trim().parse::<usize>().ok())
            .unwrap_or(0);
        format!("{line}: syntax error:\n{shown}")
    })?;

    let mut messages = Vec::new();
    let mut data_ids = HashSet::new();
    let mut enums: BTreeMap<String, Vec<(i64, String)>> = BTreeMap::new();

    for m in &dbc.messages {
        let (id, extended) = match m.id {
            MessageId::Standard(id) => (u32::from(id), false),
            MessageId::Extended(id) => (id, true),
        };
        let bo = format!("BO_ {} ", m.id.raw());
        let mline = line_of(text, None, &[&bo]);
        let err = |msg: String| format!("{mline}: message {}: {msg}", m.name);
        if !is_ident(&m.name) {
            return Err(err("name is not an identifier".into()));
        }
        if m.size > 8 {
            return Err(err(format!("length {} > 8: classic CAN only", m.size)));
        }
        let cycle_time_ms = attr_int(dbc.resolved_message_attribute(m.id, "GenMsgCycleTime"))
            .filter(|&c| c > 0)
            .ok_or_else(|| err("needs a GenMsgCycleTime attribute > 0 (ms)".into()))?;
        let data_id = attr_int(dbc.message_attribute(m.id, "E2EDataID"));
        let comment = dbc.message_comment(m.id).unwrap_or("").to_string();

        let mut signals = Vec::new();
        let mut used = 0u64;
        for s in &m.signals {
            let sline = line_of(text, Some(&bo), &["SG_ ", &format!(" {} ", s.name)]);
            let serr = |msg: String| format!("{sline}: signal {}.{}: {msg}", m.name, s.name);
            if !is_ident(&s.name) || s.name.chars().any(|c| c.is_ascii_uppercase()) {
                return Err(serr("names must be snake_case identifiers (they become Rust fields)".into()));
            }
            if s.multiplexer_indicator != MultiplexIndicator::Plain {
                return Err(serr("multiplexed signals are not supported".into()));
            }
            if s.size == 0 || s.size > 64 {
                return Err(serr(format!("size {} out of 1..=64", s.size)));
            }
            if !(s.factor.is_finite() && s.factor != 0.0 && s.offset.is_finite()) {
                return Err(serr("factor must be finite and non-zero, offset finite".into()));
            }
            let signed = s.value_type == ValueType::Signed;
            let (min, max) = (num(&s.min), num(&s.max));
            if min.partial_cmp(&max).is_none_or(|o| o.is_gt()) {
                return Err(serr(format!("min {min} > max {max}")));
            }
            let (bits_lo, bits_hi) = if signed {
                (-(1i128 << (s.size - 1)), (1i128 << (s.size - 1)) - 1)
            } else {
                (0, (1i128 << s.size) - 1)
            };
            // Raw bounds equivalent to [min, max] with cantools' tolerance of 1e-6 LSB.
            let a = (min - s.offset) / s.factor;
            let b = (max - s.offset) / s.factor;
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            let raw_min = (lo - 1e-6).ceil() as i128;
            let raw_max = (hi + 1e-6).floor() as i128;
            if raw_min < bits_lo || raw_max > bits_hi {
                return Err(serr(format!(
                    "range [{min}, {max}] needs raw {raw_min}..={raw_max}, beyond its {} bits",
                    s.size
                )));
            }
            let choices: Vec<(i64, String)> = dbc
                .value_descriptions_for_signal(m.id, &s.name)
                .map(|v| v.iter().map(|d| (d.id, d.description.clone())).collect())
                .unwrap_or_default();
            // A count or a code is an integer; a physical quantity (it has a unit) is an f64 in
            // SI even at factor 1 (forces in N).
            let integer = s.factor == 1.0 && s.offset == 0.0 && s.unit.is_empty();
            let kind = match s.name.as_str() {
                "e2e_crc" => FieldKind::E2eCrc,
                "e2e_counter" => FieldKind::E2eCounter,
                _ if integer && s.size == 1 && !signed => FieldKind::Bool,
                _ if integer
                    && !choices.is_empty()
                    && (raw_min..=raw_max).all(|r| choices.iter().any(|(c, _)| i128::from(*c) == r)) =>
                {
                    let ename = camel(&s.name);
                    for (_, d) in &choices {
                        if !is_ident(&camel(d)) {
                            return Err(serr(format!("value description {d:?} is not an identifier")));
                        }
                    }
                    if let Some(prev) = enums.get(&ename) {
                        if *prev != choices {
                            return Err(serr(format!("value table differs from another signal named {}", s.name)));
                        }
                    } else {
                        enums.insert(ename.clone(), choices.clone());
                    }
                    FieldKind::Enum(ename)
                }
                _ if integer => FieldKind::Int(match (signed, s.size) {
                    (false, 0..=8) => "u8",
                    (false, 9..=16) => "u16",
                    (false, 17..=32) => "u32",
                    (false, _) => "u64",
                    (true, 0..=8) => "i8",
                    (true, 9..=16) => "i16",
                    (true, 17..=32) => "i32",
                    (true, _) => "i64",
                }),
                _ => FieldKind::Float,
            };
            let sig = Sig {
                name: s.name.clone(),
                start_bit: s.start_bit,
                size: s.size,
                big_endian: s.byte_order == ByteOrder::BigEndian,
                signed,
                factor: s.factor,
                offset: s.offset,
                min,
                max,
                raw_min: raw_min as i64,
                raw_max: raw_max as i64,
                unit: s.unit.clone(),
                comment: dbc.signal_comment(m.id, &s.name).unwrap_or("").to_string(),
                choices,
                kind,
            };
            let mask = occupied_bits(&sig).map_err(&serr)?;
            let len_mask = if m.size == 8 { u64::MAX } else { (1u64 << (8 * m.size)) - 1 };
            if mask & !len_mask != 0 {
                return Err(serr(format!("does not fit in the message's {} bytes", m.size)));
            }
            if mask & used != 0 {
                return Err(serr("overlaps another signal".into()));
            }
            used |= mask;
            signals.push(sig);
        }

        let crc = signals.iter().position(|s| s.kind == FieldKind::E2eCrc);
        let ctr = signals.iter().position(|s| s.kind == FieldKind::E2eCounter);
        match (crc, ctr, data_id) {
            (None, None, None) => {}
            (Some(c), Some(k), Some(did)) => {
                let (c, k) = (&signals[c], &signals[k]);
                if c.big_endian || c.start_bit != 0 || c.size != 8 || c.signed {
                    return Err(err("e2e_crc must be 0|8@1+ (byte 0)".into()));
                }
                if k.big_endian || k.start_bit != 8 || k.size != 4 || k.signed {
                    return Err(err("e2e_counter must be 8|4@1+".into()));
                }
                if did > 0xFFFF || !data_ids.insert(did) {
                    return Err(err(format!("E2EDataID {did} is out of range or not unique")));
                }
            }
            _ => {
                return Err(err("E2E protection needs all of e2e_crc, e2e_counter and an E2EDataID attribute".into()));
            }
        }

        messages.push(Msg {
            name: m.name.clone(),
            id,
            extended,
            len: m.size,
            sender: m.transmitter.clone().unwrap_or_default(),
            comment,
            cycle_time_ms,
            data_id,
            signals,
        });
    }
    Ok(emit(&messages, &enums))
}

fn doc(out: &mut String, indent: &str, text: &str) {
    for line in text.lines() {
        let _ = writeln!(out, "{indent}/// {}", line.trim());
    }
}

fn emit(messages: &[Msg], enums: &BTreeMap<String, Vec<(i64, String)>>) -> String {
    let mut o = String::new();
    o.push_str("// @generated by dbc/build.rs from dbc/railrig.dbc. Do not edit: edit the DBC.\n\n");

    for (name, choices) in enums {
        let _ = writeln!(o, "/// Value table of the `{name}` signals (DBC `VAL_`).");
        o.push_str("#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]\n#[repr(u8)]\n");
        let _ = writeln!(o, "pub enum {name} {{");
        for (i, (v, d)) in choices.iter().enumerate() {
            let _ = writeln!(o, "    /// `{v}` = \"{d}\"");
            if i == 0 {
                o.push_str("    #[default]\n");
            }
            let _ = writeln!(o, "    {} = {v},", camel(d));
        }
        o.push_str("}\n\n");
        let _ = writeln!(o, "impl {name} {{");
        o.push_str("    /// The raw value on the bus.\n    pub const fn raw(self) -> i64 { self as i64 }\n");
        o.push_str("    /// The variant for a raw value, if the value table names it.\n");
        o.push_str("    pub const fn from_raw(raw: i64) -> Option<Self> {\n        match raw {\n");
        for (v, d) in choices {
            let _ = writeln!(o, "            {v} => Some(Self::{}),", camel(d));
        }
        o.push_str("            _ => None,\n        }\n    }\n");
        o.push_str("    /// The DBC's name for this value.\n    pub const fn name(self) -> &'static str {\n        match self {\n");
        for (_, d) in choices {
            let _ = writeln!(o, "            Self::{} => {d:?},", camel(d));
        }
        o.push_str("        }\n    }\n}\n\n");
    }

    o.push_str("/// Every message of the DBC, in file order.\npub static MESSAGES: &[MessageSpec] = &[\n");
    for m in messages {
        let crc = m.signals.iter().position(|s| s.kind == FieldKind::E2eCrc);
        let ctr = m.signals.iter().position(|s| s.kind == FieldKind::E2eCounter);
        let e2e = match (crc, ctr, m.data_id) {
            (Some(c), Some(k), Some(d)) => {
                format!("Some(E2eLayout {{ data_id: {d}, crc_signal: {c}, counter_signal: {k} }})")
            }
            _ => "None".into(),
        };
        let idexpr = if m.extended {
            format!("CanId::extended_const({:#X})", m.id)
        } else {
            format!("CanId::standard_const({:#X})", m.id)
        };
        let _ = writeln!(
            o,
            "    MessageSpec {{ name: {:?}, id: {idexpr}, len: {}, cycle_time_ms: {}, sender: {:?}, comment: {:?}, e2e: {e2e}, signals: &[",
            m.name, m.len, m.cycle_time_ms, m.sender, m.comment
        );
        for s in &m.signals {
            let choices: Vec<String> = s.choices.iter().map(|(v, d)| format!("({v}, {d:?})")).collect();
            let _ = writeln!(
                o,
                "        SignalSpec {{ name: {:?}, start_bit: {}, size: {}, byte_order: {}, signed: {}, factor: {:?}, offset: {:?}, min: {:?}, max: {:?}, raw_min: {}, raw_max: {}, unit: {:?}, comment: {:?}, choices: &[{}] }},",
                s.name,
                s.start_bit,
                s.size,
                if s.big_endian { "ByteOrder::BigEndian" } else { "ByteOrder::LittleEndian" },
                s.signed,
                s.factor,
                s.offset,
                s.min,
                s.max,
                s.raw_min,
                s.raw_max,
                s.unit,
                s.comment,
                choices.join(", ")
            );
        }
        o.push_str("    ] },\n");
    }
    o.push_str("];\n\n");

    for (idx, m) in messages.iter().enumerate() {
        let hex = format!("{:#05X}", m.id);
        doc(
            &mut o,
            "",
            &format!("`{}` ({hex}, {} bytes, every {} ms, from {}).", m.name, m.len, m.cycle_time_ms, m.sender),
        );
        o.push_str("///\n");
        doc(&mut o, "", &m.comment);
        o.push_str("#[derive(Debug, Clone, Copy, PartialEq, Default)]\n");
        let _ = writeln!(o, "pub struct {} {{", m.name);
        for s in m.signals.iter().filter(|s| !matches!(s.kind, FieldKind::E2eCrc | FieldKind::E2eCounter)) {
            let unit = if s.unit.is_empty() { String::new() } else { format!(" [{}]", s.unit) };
            doc(&mut o, "    ", &format!("{}{unit}, {} ..= {}.", s.comment, s.min, s.max));
            let ty = match &s.kind {
                FieldKind::Bool => "bool".to_string(),
                FieldKind::Int(t) => t.to_string(),
                FieldKind::Enum(e) => e.clone(),
                FieldKind::Float => "f64".into(),
                // Filtered out just above; the generator runs at build time only.
                FieldKind::E2eCrc | FieldKind::E2eCounter => continue,
            };
            let _ = writeln!(o, "    pub {}: {ty},", s.name);
        }
        o.push_str("}\n\n");

        // The DBC's physical range of every numeric signal, so limits are derived, never retyped.
        let _ = writeln!(o, "impl {} {{", m.name);
        for s in m.signals.iter().filter(|s| matches!(s.kind, FieldKind::Float | FieldKind::Int(_))) {
            let unit = if s.unit.is_empty() { String::new() } else { format!(" [{}]", s.unit) };
            let upper = s.name.to_ascii_uppercase();
            let _ = writeln!(o, "    /// Smallest value of `{}` the DBC allows{unit}.", s.name);
            let _ = writeln!(o, "    pub const {upper}_MIN: f64 = {:?};", s.min);
            let _ = writeln!(o, "    /// Largest value of `{}` the DBC allows{unit}.", s.name);
            let _ = writeln!(o, "    pub const {upper}_MAX: f64 = {:?};", s.max);
        }
        o.push_str("}\n\n");

        let _ = writeln!(o, "impl TypedMessage for {} {{", m.name);
        let _ = writeln!(o, "    const INDEX: usize = {idx};");
        o.push_str("    fn encode_payload(&self, data: &mut [u8; 8]) -> Result<(), EncodeError> {\n");
        o.push_str("        let sigs = Self::spec().signals;\n");
        for (i, s) in m.signals.iter().enumerate() {
            let f = &s.name;
            match &s.kind {
                FieldKind::E2eCrc | FieldKind::E2eCounter => {}
                FieldKind::Bool => {
                    let _ = writeln!(o, "        codec::set_raw(&sigs[{i}], data, i64::from(self.{f}))?;");
                }
                FieldKind::Int(_) => {
                    let _ = writeln!(o, "        codec::set_raw(&sigs[{i}], data, self.{f} as i64)?;");
                }
                FieldKind::Enum(_) => {
                    let _ = writeln!(o, "        codec::set_raw(&sigs[{i}], data, self.{f}.raw())?;");
                }
                FieldKind::Float => {
                    let _ = writeln!(o, "        codec::set_physical(&sigs[{i}], data, self.{f})?;");
                }
            }
        }
        o.push_str("        Ok(())\n    }\n");
        o.push_str("    fn decode_payload(data: &[u8; 8]) -> Result<Self, DecodeError> {\n");
        o.push_str("        let sigs = Self::spec().signals;\n        Ok(Self {\n");
        for (i, s) in m.signals.iter().enumerate() {
            let f = &s.name;
            match &s.kind {
                FieldKind::E2eCrc | FieldKind::E2eCounter => {}
                FieldKind::Bool => {
                    let _ = writeln!(o, "            {f}: codec::get_checked(&sigs[{i}], data)? != 0,");
                }
                FieldKind::Int(t) => {
                    let _ = writeln!(o, "            {f}: codec::get_checked(&sigs[{i}], data)? as {t},");
                }
                FieldKind::Enum(e) => {
                    let _ = writeln!(
                        o,
                        "            {f}: {{ let raw = codec::get_checked(&sigs[{i}], data)?; {e}::from_raw(raw).ok_or(DecodeError::OutOfRange {{ message: Self::spec().name, signal: sigs[{i}].name, raw, meaning: None }})? }},"
                    );
                }
                FieldKind::Float => {
                    let _ = writeln!(o, "            {f}: codec::get_physical(&sigs[{i}], data)?,");
                }
            }
        }
        o.push_str("        })\n    }\n}\n\n");
    }

    o.push_str("/// Any message of the DBC, decoded.\n#[derive(Debug, Clone, Copy, PartialEq)]\npub enum Message {\n");
    for m in messages {
        let _ = writeln!(o, "    /// See [`{0}`].\n    {0}({0}),", m.name);
    }
    o.push_str("}\n\nimpl Message {\n");
    o.push_str("    /// Decodes a frame by its ID. E2E fields are not checked here: see [`crate::e2e`].\n");
    o.push_str("    pub fn decode(frame: &CanFrame) -> Result<Self, DecodeError> {\n        match frame.id() {\n");
    for m in messages {
        let _ = writeln!(o, "            id if id == {0}::ID => {0}::decode(frame).map(Self::{0}),", m.name);
    }
    o.push_str("            id => Err(DecodeError::UnknownId(id)),\n        }\n    }\n");
    o.push_str("    /// Encodes with a zero E2E header (see [`crate::e2e::E2eTx::protect`]).\n    pub fn encode(&self) -> Result<CanFrame, EncodeError> {\n        match self {\n");
    for m in messages {
        let _ = writeln!(o, "            Self::{0}(m) => m.encode(),", m.name);
    }
    o.push_str("        }\n    }\n");
    o.push_str("    /// The static description of this message.\n    pub fn spec(&self) -> &'static MessageSpec {\n        match self {\n");
    for m in messages {
        let _ = writeln!(o, "            Self::{0}(_) => {0}::spec(),", m.name);
    }
    o.push_str("        }\n    }\n}\n");
    o
}
