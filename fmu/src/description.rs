//! `modelDescription.xml`: what an importer needs of it, for FMI 2.0 and 3.0.
//!
//! Only what is read here is checked; every other attribute and element (units, `displayUnit`,
//! `nominal`, vendor annotations, ...) is skipped, as the standard asks of importers, so that
//! the files SIMPACK, Dymola or Simulink write load as they are. The text is untrusted: its size
//! is capped, a DTD is refused (no entity can expand), and the node count is capped.

use std::fmt;

/// Largest `modelDescription.xml` read, bytes. Exports with tens of thousands of variables are
/// a few MB.
pub const MAX_DESCRIPTION_BYTES: u64 = 32 << 20;
/// Most XML nodes parsed.
const MAX_NODES: u32 = 4_000_000;

/// Why a model description cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum DescriptionError {
    /// Not well-formed XML, or a DTD (refused: entity expansion).
    #[error("modelDescription.xml is not usable XML: {0}")]
    Xml(String),
    /// Larger than [`MAX_DESCRIPTION_BYTES`].
    #[error("modelDescription.xml is {0} bytes, more than the {MAX_DESCRIPTION_BYTES} read")]
    TooLarge(u64),
    /// A required attribute is missing or malformed.
    #[error("modelDescription.xml: {0}")]
    Invalid(String),
}

/// The FMI version of an FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0.
    V2,
    /// FMI 3.0.
    V3,
}

impl fmt::Display for FmiVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::V2 => "2.0",
            Self::V3 => "3.0",
        })
    }
}

/// A variable's type, in FMI 3.0's names (FMI 2.0's `Real` is `Float64`, `Integer` is `Int32`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    Float32,
    Float64,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Boolean,
    String,
    Binary,
    /// Read and written as `Int64` (FMI 3.0) or `Integer` (FMI 2.0).
    Enumeration,
    Clock,
}

impl VarType {
    /// Whether the value is a number (or a boolean) that can be read as an `f64`.
    pub fn is_numeric(self) -> bool {
        !matches!(self, Self::String | Self::Binary | Self::Clock)
    }

    fn of_v3(element: &str) -> Option<Self> {
        Some(match element {
            "Float32" => Self::Float32,
            "Float64" => Self::Float64,
            "Int8" => Self::Int8,
            "UInt8" => Self::UInt8,
            "Int16" => Self::Int16,
            "UInt16" => Self::UInt16,
            "Int32" => Self::Int32,
            "UInt32" => Self::UInt32,
            "Int64" => Self::Int64,
            "UInt64" => Self::UInt64,
            "Boolean" => Self::Boolean,
            "String" => Self::String,
            "Binary" => Self::Binary,
            "Enumeration" => Self::Enumeration,
            "Clock" => Self::Clock,
            _ => return None,
        })
    }

    fn of_v2(element: &str) -> Option<Self> {
        Some(match element {
            "Real" => Self::Float64,
            "Integer" => Self::Int32,
            "Boolean" => Self::Boolean,
            "String" => Self::String,
            "Enumeration" => Self::Enumeration,
            _ => return None,
        })
    }

    /// The type's name in the FMU's own FMI version.
    pub fn name(self, version: FmiVersion) -> &'static str {
        match (version, self) {
            (FmiVersion::V2, Self::Float64) => "Real",
            (FmiVersion::V2, Self::Int32) => "Integer",
            (_, t) => match t {
                Self::Float32 => "Float32",
                Self::Float64 => "Float64",
                Self::Int8 => "Int8",
                Self::UInt8 => "UInt8",
                Self::Int16 => "Int16",
                Self::UInt16 => "UInt16",
                Self::Int32 => "Int32",
                Self::UInt32 => "UInt32",
                Self::Int64 => "Int64",
                Self::UInt64 => "UInt64",
                Self::Boolean => "Boolean",
                Self::String => "String",
                Self::Binary => "Binary",
                Self::Enumeration => "Enumeration",
                Self::Clock => "Clock",
            },
        }
    }
}

/// A variable's causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    StructuralParameter,
    Input,
    Output,
    Local,
    Independent,
}

impl Causality {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "parameter" => Self::Parameter,
            "calculatedParameter" => Self::CalculatedParameter,
            "structuralParameter" => Self::StructuralParameter,
            "input" => Self::Input,
            "output" => Self::Output,
            "local" => Self::Local,
            "independent" => Self::Independent,
            _ => return None,
        })
    }
}

impl fmt::Display for Causality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Parameter => "parameter",
            Self::CalculatedParameter => "calculatedParameter",
            Self::StructuralParameter => "structuralParameter",
            Self::Input => "input",
            Self::Output => "output",
            Self::Local => "local",
            Self::Independent => "independent",
        })
    }
}

/// A variable's variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Variability {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "constant" => Self::Constant,
            "fixed" => Self::Fixed,
            "tunable" => Self::Tunable,
            "discrete" => Self::Discrete,
            "continuous" => Self::Continuous,
            _ => return None,
        })
    }
}

impl fmt::Display for Variability {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Constant => "constant",
            Self::Fixed => "fixed",
            Self::Tunable => "tunable",
            Self::Discrete => "discrete",
            Self::Continuous => "continuous",
        })
    }
}

/// One array dimension of an FMI 3.0 variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    /// A fixed size.
    Fixed(u64),
    /// The size is the value of this structural parameter.
    Reference(u32),
}

/// One model variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    pub var_type: VarType,
    pub causality: Causality,
    pub variability: Variability,
    /// The `start` attribute as written (space-separated for arrays).
    pub start: Option<String>,
    /// Array dimensions (FMI 3.0); empty for a scalar.
    pub dimensions: Vec<Dimension>,
}

/// The `<CoSimulation>` element.
#[derive(Debug, Clone, PartialEq)]
pub struct CoSimulation {
    /// The shared library's name without extension.
    pub model_identifier: String,
    pub can_handle_variable_step: bool,
    /// FMI 3.0's `fixedInternalStepSize`, s.
    pub fixed_internal_step_s: Option<f64>,
}

/// `<DefaultExperiment>`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DefaultExperiment {
    pub start_s: Option<f64>,
    pub stop_s: Option<f64>,
    pub step_s: Option<f64>,
}

/// What the importer reads of `modelDescription.xml`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    pub version: FmiVersion,
    pub model_name: String,
    /// FMI 2.0's `guid`, FMI 3.0's `instantiationToken`.
    pub token: String,
    pub co_simulation: Option<CoSimulation>,
    pub model_exchange: bool,
    pub scheduled_execution: bool,
    pub default_experiment: DefaultExperiment,
    pub variables: Vec<Variable>,
}

impl ModelDescription {
    /// Parses the text of a `modelDescription.xml`.
    pub fn parse(text: &str) -> Result<Self, DescriptionError> {
        if text.len() as u64 > MAX_DESCRIPTION_BYTES {
            return Err(DescriptionError::TooLarge(text.len() as u64));
        }
        let opt = roxmltree::ParsingOptions { allow_dtd: false, nodes_limit: MAX_NODES, ..Default::default() };
        let doc =
            roxmltree::Document::parse_with_options(text, opt).map_err(|e| DescriptionError::Xml(e.to_string()))?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(invalid(format!(
                "the root element is <{}>, not <fmiModelDescription>",
                root.tag_name().name()
            )));
        }
        let version_text = root.attribute("fmiVersion").ok_or_else(|| invalid("no fmiVersion attribute".into()))?;
        let version = if version_text == "2.0" {
            FmiVersion::V2
        } else if version_text.starts_with("3.") {
            FmiVersion::V3
        } else {
            return Err(invalid(format!("fmiVersion \"{}\" is neither 2.0 nor 3.x", clip(version_text))));
        };
        let token_attr = match version {
            FmiVersion::V2 => "guid",
            FmiVersion::V3 => "instantiationToken",
        };
        let token = root.attribute(token_attr).ok_or_else(|| invalid(format!("no {token_attr} attribute")))?.to_owned();
        let model_name = root.attribute("modelName").unwrap_or_default().to_owned();
        let mut md = Self {
            version,
            model_name,
            token,
            co_simulation: None,
            model_exchange: false,
            scheduled_execution: false,
            default_experiment: DefaultExperiment::default(),
            variables: Vec::new(),
        };
        for child in root.children().filter(roxmltree::Node::is_element) {
            match child.tag_name().name() {
                "CoSimulation" => {
                    let model_identifier = child
                        .attribute("modelIdentifier")
                        .ok_or_else(|| invalid("<CoSimulation> has no modelIdentifier".into()))?;
                    check_identifier(model_identifier)?;
                    md.co_simulation = Some(CoSimulation {
                        model_identifier: model_identifier.to_owned(),
                        can_handle_variable_step: bool_attr(child, "canHandleVariableCommunicationStepSize")?
                            .unwrap_or(false),
                        fixed_internal_step_s: f64_attr(child, "fixedInternalStepSize")?,
                    });
                }
                "ModelExchange" => md.model_exchange = true,
                "ScheduledExecution" => md.scheduled_execution = true,
                "DefaultExperiment" => {
                    md.default_experiment = DefaultExperiment {
                        start_s: f64_attr(child, "startTime")?,
                        stop_s: f64_attr(child, "stopTime")?,
                        step_s: f64_attr(child, "stepSize")?,
                    }
                }
                "ModelVariables" => md.variables = variables(child, version)?,
                _ => {}
            }
        }
        Ok(md)
    }

    /// The variable of that name.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The number of values a variable holds (1 for a scalar), its dimensions resolved through
    /// the structural parameters' start values.
    pub fn value_count(&self, var: &Variable) -> Result<usize, DescriptionError> {
        let mut n: u64 = 1;
        for d in &var.dimensions {
            let size = match *d {
                Dimension::Fixed(s) => s,
                Dimension::Reference(vr) => {
                    let p = self.variables.iter().find(|v| v.value_reference == vr).ok_or_else(|| {
                        invalid(format!("{}: dimension refers to unknown valueReference {vr}", var.name))
                    })?;
                    p.start
                        .as_deref()
                        .and_then(|s| s.trim().parse::<u64>().ok())
                        .ok_or_else(|| invalid(format!("{}: dimension {} has no integer start", var.name, p.name)))?
                }
            };
            n = n
                .checked_mul(size)
                .filter(|&n| n <= 1 << 24)
                .ok_or_else(|| invalid(format!("{}: array of more than {} values", var.name, 1 << 24)))?;
        }
        Ok(n as usize)
    }

    /// The names closest to `name` among the variables that pass `filter`, best first (for
    /// "did you mean" in error messages).
    pub fn nearest_names(&self, name: &str, filter: impl Fn(&Variable) -> bool, n: usize) -> Vec<String> {
        let mut scored: Vec<(usize, &str)> = self
            .variables
            .iter()
            .filter(|v| filter(v))
            .map(|v| (edit_distance(name, &v.name), v.name.as_str()))
            .collect();
        scored.sort();
        scored.into_iter().take(n).map(|(_, s)| s.to_owned()).collect()
    }
}

fn variables(node: roxmltree::Node, version: FmiVersion) -> Result<Vec<Variable>, DescriptionError> {
    let mut out = Vec::new();
    for el in node.children().filter(roxmltree::Node::is_element) {
        let (type_node, var_type) = match version {
            FmiVersion::V3 => match VarType::of_v3(el.tag_name().name()) {
                Some(t) => (el, t),
                None => continue,
            },
            FmiVersion::V2 => {
                if el.tag_name().name() != "ScalarVariable" {
                    continue;
                }
                let typed = el
                    .children()
                    .filter(roxmltree::Node::is_element)
                    .find_map(|c| VarType::of_v2(c.tag_name().name()).map(|t| (c, t)));
                match typed {
                    Some(t) => t,
                    None => return Err(invalid(format!("variable {} has no type element", name_of(el)))),
                }
            }
        };
        let name = el.attribute("name").ok_or_else(|| invalid("a variable has no name".into()))?.to_owned();
        let vr_text = el
            .attribute("valueReference")
            .ok_or_else(|| invalid(format!("variable {} has no valueReference", clip(&name))))?;
        let value_reference = vr_text
            .trim()
            .parse::<u32>()
            .map_err(|_| invalid(format!("variable {}: valueReference \"{}\"", clip(&name), clip(vr_text))))?;
        let causality = match el.attribute("causality") {
            None => Causality::Local,
            Some(c) => Causality::parse(c)
                .ok_or_else(|| invalid(format!("variable {}: causality \"{}\"", clip(&name), clip(c))))?,
        };
        let variability = match el.attribute("variability") {
            None if matches!(var_type, VarType::Float32 | VarType::Float64) => Variability::Continuous,
            None if version == FmiVersion::V2 => Variability::Continuous,
            None => Variability::Discrete,
            Some(v) => Variability::parse(v)
                .ok_or_else(|| invalid(format!("variable {}: variability \"{}\"", clip(&name), clip(v))))?,
        };
        let dimensions = el
            .children()
            .filter(|c| c.is_element() && c.tag_name().name() == "Dimension")
            .map(|d| {
                if let Some(s) = d.attribute("start") {
                    s.trim()
                        .parse()
                        .map(Dimension::Fixed)
                        .map_err(|_| invalid(format!("variable {}: Dimension start", clip(&name))))
                } else if let Some(r) = d.attribute("valueReference") {
                    r.trim()
                        .parse()
                        .map(Dimension::Reference)
                        .map_err(|_| invalid(format!("variable {}: Dimension valueReference", clip(&name))))
                } else {
                    Err(invalid(format!("variable {}: Dimension without start or valueReference", clip(&name))))
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        let var = Variable {
            start: type_node.attribute("start").map(str::to_owned),
            name,
            value_reference,
            var_type,
            causality,
            variability,
            dimensions,
        };
        // FMI 3.0 aliases: other names of the same value (FMI 2.0 writes them as variables
        // sharing a value reference, read above like any other).
        for alias in el.children().filter(|c| c.is_element() && c.tag_name().name() == "Alias") {
            let alias_name = alias
                .attribute("name")
                .ok_or_else(|| invalid(format!("an alias of {} has no name", clip(&var.name))))?;
            out.push(Variable { name: alias_name.to_owned(), ..var.clone() });
        }
        out.push(var);
    }
    Ok(out)
}

/// A model identifier names a file in `binaries/`: a plain file name, nothing that walks out.
fn check_identifier(id: &str) -> Result<(), DescriptionError> {
    let ok = !id.is_empty()
        && id.len() <= 200
        && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
        && !id.starts_with('.');
    if ok { Ok(()) } else { Err(invalid(format!("modelIdentifier \"{}\" is not a plain file name", clip(id)))) }
}

fn bool_attr(node: roxmltree::Node, name: &str) -> Result<Option<bool>, DescriptionError> {
    match node.attribute(name) {
        None => Ok(None),
        Some("true") => Ok(Some(true)),
        Some("false") => Ok(Some(false)),
        Some(other) => Err(invalid(format!("{name}=\"{}\" is not true or false", clip(other)))),
    }
}

fn f64_attr(node: roxmltree::Node, name: &str) -> Result<Option<f64>, DescriptionError> {
    match node.attribute(name) {
        None => Ok(None),
        Some(s) => match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(invalid(format!("{name}=\"{}\" is not a finite number", clip(s)))),
        },
    }
}

fn name_of<'a>(node: roxmltree::Node<'a, '_>) -> &'a str {
    node.attribute("name").unwrap_or("?")
}

fn invalid(msg: String) -> DescriptionError {
    DescriptionError::Invalid(msg)
}

/// At most 80 characters of text from the file, for messages.
fn clip(s: &str) -> String {
    crate::clip(s, 80)
}

/// Levenshtein distance (of the first 200 characters), for the nearest names in messages.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().take(200).collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().take(200).enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dtd_is_refused_before_any_entity_expands() {
        let bomb = r#"<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">]>
<fmiModelDescription fmiVersion="3.0" instantiationToken="x" modelName="&lol2;"/>"#;
        let err = ModelDescription::parse(bomb).unwrap_err().to_string();
        assert!(err.contains("DTD"), "{err}");
    }

    #[test]
    fn unknown_attributes_and_elements_are_skipped() {
        let text = r#"<fmiModelDescription fmiVersion="3.0" instantiationToken="{t}" modelName="m" vendorThing="1">
  <UnitDefinitions><Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit></UnitDefinitions>
  <CoSimulation modelIdentifier="m" canHandleVariableCommunicationStepSize="true" newFlag="x"/>
  <ModelVariables>
    <Float64 name="a" valueReference="1" causality="output" unit="m/s2" displayUnit="g" quantity="Acceleration"
             nominal="1" relativeQuantity="false" unbounded="false"/>
  </ModelVariables>
  <Annotations><Annotation type="com.vendor"><anything/></Annotation></Annotations>
</fmiModelDescription>"#;
        let md = ModelDescription::parse(text).unwrap();
        let a = md.variable("a").unwrap();
        assert_eq!(
            (a.var_type, a.causality, a.variability),
            (VarType::Float64, Causality::Output, Variability::Continuous)
        );
        assert!(md.co_simulation.unwrap().can_handle_variable_step);
    }

    #[test]
    fn aliases_are_variables_of_the_same_value() {
        let text = r#"<fmiModelDescription fmiVersion="3.0" instantiationToken="t"><ModelVariables>
<Float64 name="h" valueReference="1" causality="output"><Alias name="h_ft" displayUnit="ft"/></Float64>
</ModelVariables></fmiModelDescription>"#;
        let md = ModelDescription::parse(text).unwrap();
        let (h, ft) = (md.variable("h").unwrap(), md.variable("h_ft").unwrap());
        assert_eq!((ft.value_reference, ft.causality, ft.var_type), (h.value_reference, h.causality, h.var_type));
    }

    #[test]
    fn a_model_identifier_that_walks_out_is_refused() {
        let text = r#"<fmiModelDescription fmiVersion="2.0" guid="g"><CoSimulation modelIdentifier="../../lib/evil"/></fmiModelDescription>"#;
        let err = ModelDescription::parse(text).unwrap_err().to_string();
        assert!(err.contains("not a plain file name"), "{err}");
    }

    #[test]
    fn nearest_names_rank_by_edit_distance() {
        let text = r#"<fmiModelDescription fmiVersion="2.0" guid="g"><ModelVariables>
<ScalarVariable name="body_accel_front" valueReference="1" causality="output"><Real/></ScalarVariable>
<ScalarVariable name="body_accel_rear" valueReference="2" causality="output"><Real/></ScalarVariable>
<ScalarVariable name="speed" valueReference="3" causality="parameter" variability="fixed"><Real start="83"/></ScalarVariable>
</ModelVariables></fmiModelDescription>"#;
        let md = ModelDescription::parse(text).unwrap();
        assert_eq!(
            md.nearest_names("body_acel_front", |v| v.causality == Causality::Output, 2),
            ["body_accel_front", "body_accel_rear"]
        );
    }
}
