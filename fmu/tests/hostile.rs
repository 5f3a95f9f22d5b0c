//! FMU archives as an attacker would write them: each is refused with a message before anything
//! is written outside the importer's own temporary directory, or loaded.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a panic is a failed check

use std::io::Write;
use std::path::{Path, PathBuf};

use fmu::archive::{self, Limits};
use zip::write::SimpleFileOptions;

/// A folder of the test's own, removed at the end: what the importer leaves there is checked.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("railrig-fmu-test-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(p.join("tmp")).unwrap();
        Self(p)
    }
    fn tmp(&self) -> PathBuf {
        self.0.join("tmp")
    }
    /// What the extraction left in its parent directory.
    fn left_over(&self) -> Vec<String> {
        std::fs::read_dir(self.tmp()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

const MD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{t}">
  <CoSimulation modelIdentifier="m"/>
  <ModelVariables><Float64 name="y" valueReference="1" causality="output"/></ModelVariables>
</fmiModelDescription>"#;

fn write_zip(path: &Path, build: impl FnOnce(&mut zip::ZipWriter<std::fs::File>)) {
    let mut z = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    build(&mut z);
    z.finish().unwrap();
}

fn file(z: &mut zip::ZipWriter<std::fs::File>, name: &str, data: &[u8]) {
    z.start_file(name, SimpleFileOptions::default()).unwrap();
    z.write_all(data).unwrap();
}

fn refusal(s: &Scratch, fmu: &Path) -> String {
    let err = archive::extract(fmu, Limits::default(), &s.tmp()).unwrap_err().to_string();
    assert!(s.left_over().is_empty(), "left behind: {:?}", s.left_over());
    err
}

#[test]
fn zip_slip_is_refused_and_nothing_is_written() {
    let s = Scratch::new("slip");
    for (i, evil) in ["../escaped.txt", "resources/../../escaped.txt", "/tmp/escaped-absolute.txt"].iter().enumerate() {
        let fmu = s.0.join(format!("slip{i}.fmu"));
        write_zip(&fmu, |z| {
            file(z, "modelDescription.xml", MD.as_bytes());
            file(z, evil, b"owned");
        });
        let err = refusal(&s, &fmu);
        assert!(err.contains("is absolute or walks out with \"..\""), "{err}");
        assert!(err.contains("refused before anything was extracted"), "{err}");
        assert!(!s.0.join("escaped.txt").exists() && !s.tmp().join("escaped.txt").exists());
    }
}

#[test]
fn a_symbolic_link_is_refused() {
    let s = Scratch::new("symlink");
    let fmu = s.0.join("link.fmu");
    write_zip(&fmu, |z| {
        file(z, "modelDescription.xml", MD.as_bytes());
        z.add_symlink("resources/passwd", "/etc/passwd", SimpleFileOptions::default()).unwrap();
    });
    let err = refusal(&s, &fmu);
    assert!(err.contains("\"resources/passwd\" is a symbolic link"), "{err}");
}

#[test]
fn an_archive_of_too_many_entries_is_refused() {
    let s = Scratch::new("entries");
    let fmu = s.0.join("many.fmu");
    let max = Limits::default().max_entries;
    write_zip(&fmu, |z| {
        for i in 0..=max {
            z.start_file(format!("resources/{i}"), SimpleFileOptions::default()).unwrap();
        }
    });
    let err = refusal(&s, &fmu);
    assert!(err.contains(&format!("has {} entries, more than the {max}", max + 1)), "{err}");
}

#[test]
fn a_zip_bomb_is_refused_by_its_declared_size_and_by_what_it_inflates() {
    let s = Scratch::new("bomb");
    let fmu = s.0.join("bomb.fmu");
    // 64 MiB of zeros deflate to ~64 KiB; the cap is lowered to 16 MiB so the test stays quick
    // (the default is 2 GiB: `Limits::default`).
    let limits = Limits { max_total_bytes: 16 << 20, ..Limits::default() };
    write_zip(&fmu, |z| {
        file(z, "modelDescription.xml", MD.as_bytes());
        z.start_file("resources/zeros", SimpleFileOptions::default()).unwrap();
        let block = vec![0u8; 1 << 20];
        for _ in 0..64 {
            z.write_all(&block).unwrap();
        }
    });
    assert!(std::fs::metadata(&fmu).unwrap().len() < 1 << 20);
    let err = archive::extract(&fmu, limits, &s.tmp()).unwrap_err().to_string();
    assert!(err.contains("expands to more than 16777216 bytes: refused (a zip bomb"), "{err}");
    assert!(s.left_over().is_empty());
    assert_eq!(Limits::default().max_total_bytes, 2 << 30);
}

#[test]
fn entity_expansion_in_the_model_description_is_refused() {
    let s = Scratch::new("xxe");
    let fmu = s.0.join("xxe.fmu");
    let laughs = r#"<?xml version="1.0"?>
<!DOCTYPE fmi [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;"><!ENTITY c "&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;">]>
<fmiModelDescription fmiVersion="3.0" modelName="&c;" instantiationToken="t"><CoSimulation modelIdentifier="m"/></fmiModelDescription>"#;
    write_zip(&fmu, |z| file(z, "modelDescription.xml", laughs.as_bytes()));
    let err = fmu::Fmu::open(&fmu).unwrap_err().to_string();
    assert!(err.contains("xxe.fmu: modelDescription.xml is not usable XML") && err.contains("DTD"), "{err}");
    let external =
        MD.replace("<fmiModelDescription", "<!DOCTYPE x SYSTEM \"file:///etc/passwd\">\n<fmiModelDescription");
    write_zip(&fmu, |z| file(z, "modelDescription.xml", external.as_bytes()));
    let err = fmu::Fmu::open(&fmu).unwrap_err().to_string();
    assert!(err.contains("DTD"), "{err}");
}

#[test]
fn a_binary_for_another_platform_is_refused_before_it_is_loaded() {
    let s = Scratch::new("platform");
    let fmu = s.0.join("arm.fmu");
    // The ELF header of an AArch64 shared object, in the x86_64 folder.
    let mut elf = vec![0u8; 64];
    elf[..4].copy_from_slice(b"\x7fELF");
    (elf[4], elf[5], elf[6]) = (2, 1, 1);
    elf[16] = 3; // ET_DYN
    elf[18..20].copy_from_slice(&183u16.to_le_bytes());
    write_zip(&fmu, |z| {
        file(z, "modelDescription.xml", MD.as_bytes());
        file(z, "binaries/x86_64-linux/m.so", &elf);
    });
    let err = fmu::Fmu::open(&fmu).unwrap_err().to_string();
    assert!(err.contains("binaries/x86_64-linux/m.so is built for AArch64 (ELF machine 183), not x86_64"), "{err}");

    write_zip(&fmu, |z| {
        file(z, "modelDescription.xml", MD.as_bytes());
        file(z, "binaries/x86_64-windows/m.dll", b"MZ");
        file(z, "binaries/aarch64-darwin/m.dylib", b"\xcf\xfa\xed\xfe");
    });
    let err = fmu::Fmu::open(&fmu).unwrap_err().to_string();
    assert!(
        err.contains("no binaries/x86_64-linux/m.so (this machine runs x86_64 Linux); its binaries: aarch64-darwin, x86_64-windows"),
        "{err}"
    );
}

#[test]
fn not_a_zip_and_no_model_description_are_refused() {
    let s = Scratch::new("notzip");
    let fmu = s.0.join("text.fmu");
    std::fs::write(&fmu, "not an archive").unwrap();
    let err = refusal(&s, &fmu);
    assert!(err.contains("is not a zip archive (an FMU is one)"), "{err}");
    write_zip(&fmu, |z| file(z, "resources/y.txt", b"a"));
    let err = fmu::Fmu::open(&fmu).unwrap_err().to_string();
    assert!(err.contains("the archive has no modelDescription.xml"), "{err}");
}
