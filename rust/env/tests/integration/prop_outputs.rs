//! Property tests of the one output writer (`quadgain_env::output`, issue 21): for generated
//! file-system layouts (inputs reached through paths, `./` and `..` spellings, chains of
//! symbolic links, hard links; FIFOs, folders and dangling links as targets), an output is
//! refused exactly when it resolves to an input or to something that is not a regular file;
//! inputs never change; a refused or failed write leaves the target as it was and no
//! temporary file behind; a committed write holds exactly the new bytes. Bounded: 96 cases.
#![cfg(unix)]
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use proptest::prelude::*;
use quadgain_env::output::{AtomicFile, OutputError, OutputFolder};
use quadgain_env::study::{self, StudySpec};

static CASE: AtomicU64 = AtomicU64::new(0);

fn scratch() -> PathBuf {
    let n = CASE.fetch_add(1, Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("quadgain-prop-out-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("sub")).expect("scratch");
    d
}

/// How the output names a file.
#[derive(Debug, Clone)]
enum Target {
    /// input `i` by its own path
    Input(usize),
    /// input `i` as `sub/../NAME`
    Dotted(usize),
    /// a hard link to input `i`
    HardLink(usize),
    /// a chain of `depth` symbolic links ending at input `i`
    LinkChain(usize, usize),
    /// a fresh name
    Fresh,
    /// an existing regular file that is no input
    Other,
    /// a symbolic link to a regular file that is no input (written through)
    LinkToOther,
    /// a FIFO
    Fifo,
    /// a folder
    Folder,
    /// a dangling symbolic link
    Dangling,
}

fn target() -> impl Strategy<Value = Target> {
    prop_oneof![
        (0..3usize).prop_map(Target::Input),
        (0..3usize).prop_map(Target::Dotted),
        (0..3usize).prop_map(Target::HardLink),
        (0..3usize, 1..4usize).prop_map(|(i, d)| Target::LinkChain(i, d)),
        Just(Target::Fresh),
        Just(Target::Other),
        Just(Target::LinkToOther),
        Just(Target::Fifo),
        Just(Target::Folder),
        Just(Target::Dangling),
    ]
}

fn temporaries(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for sub in [dir.to_path_buf(), dir.join("sub")] {
        for e in std::fs::read_dir(sub).expect("list").filter_map(Result::ok) {
            let n = e.file_name().to_string_lossy().into_owned();
            if n.contains(".tmp-") {
                out.push(n);
            }
        }
    }
    out
}

/// Lays out `target` in `d` and returns its path.
fn make(d: &Path, inputs: &[PathBuf], t: &Target) -> PathBuf {
    match t {
        Target::Input(i) => inputs[*i].clone(),
        Target::Dotted(i) => d.join("sub/..").join(inputs[*i].file_name().expect("name")),
        Target::HardLink(i) => {
            let p = d.join(format!("hard{i}"));
            std::fs::hard_link(&inputs[*i], &p).expect("hard link");
            p
        }
        Target::LinkChain(i, depth) => {
            let mut to = inputs[*i].clone();
            for k in 0..*depth {
                let p = d.join("sub").join(format!("link{k}"));
                std::os::unix::fs::symlink(&to, &p).expect("symlink");
                to = p;
            }
            to
        }
        Target::Fresh => d.join("fresh.out"),
        Target::Other | Target::LinkToOther => {
            let p = d.join("other.out");
            std::fs::write(&p, b"other").expect("write");
            if matches!(t, Target::LinkToOther) {
                let l = d.join("sub/other-link");
                std::os::unix::fs::symlink(&p, &l).expect("symlink");
                return l;
            }
            p
        }
        Target::Fifo => {
            let p = d.join("fifo");
            let st = std::process::Command::new("mkfifo").arg(&p).status().expect("mkfifo");
            assert!(st.success());
            p
        }
        Target::Folder => d.join("sub"),
        Target::Dangling => {
            let p = d.join("dangling");
            std::os::unix::fs::symlink(d.join("nowhere"), &p).expect("symlink");
            p
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn an_output_is_refused_exactly_when_it_is_an_input_or_not_a_regular_file(
        t in target(),
        n_inputs in 1..4usize,
        content in prop::collection::vec(any::<u8>(), 0..64),
        fail in any::<bool>(),
    ) {
        let d = scratch();
        let inputs: Vec<PathBuf> = (0..3).map(|i| {
            let p = d.join(format!("in{i}.json"));
            std::fs::write(&p, format!("input {i}")).expect("write input");
            p
        }).collect();
        let given = &inputs[..n_inputs];
        let path = make(&d, &inputs, &t);
        // (never opened when it is a FIFO: a read would wait for a writer)
        let regular = |p: &Path| std::fs::metadata(p).is_ok_and(|m| m.is_file());
        let before_target = if regular(&path) { std::fs::read(&path).ok() } else { None };
        let r = AtomicFile::create(&path, given);
        let is_input = match t {
            Target::Input(i) | Target::Dotted(i) | Target::HardLink(i) | Target::LinkChain(i, _) => i < n_inputs,
            _ => false,
        };
        match (&t, &r) {
            (_, Err(OutputError::OverwritesInput { .. })) => prop_assert!(is_input, "refused as an input: {t:?}"),
            (Target::Fifo | Target::Folder | Target::Dangling, Err(OutputError::NotRegularFile { .. })) => {}
            (_, Err(e)) => prop_assert!(false, "unexpected refusal of {t:?}: {e}"),
            (_, Ok(_)) => prop_assert!(!is_input && !matches!(t, Target::Fifo | Target::Folder | Target::Dangling), "accepted {t:?}"),
        }
        if let Ok(f) = r {
            let result = f.commit(|w| {
                w.write_all(&content)?;
                if fail { Err(std::io::Error::other("simulated full disk")) } else { Ok(()) }
            });
            let now = if regular(&path) { std::fs::read(&path).ok() } else { None };
            if fail {
                prop_assert!(result.is_err());
                prop_assert_eq!(now, before_target, "a failed write leaves the target as it was");
            } else {
                prop_assert!(result.is_ok(), "{:?}", result);
                prop_assert_eq!(now, Some(content.clone()));
                if matches!(t, Target::LinkToOther) {
                    prop_assert!(std::fs::symlink_metadata(&path).expect("meta").file_type().is_symlink(), "written through");
                    prop_assert_eq!(std::fs::read(d.join("other.out")).expect("read"), content.clone());
                }
            }
        }
        for (i, p) in given.iter().enumerate() {
            prop_assert_eq!(std::fs::read_to_string(p).expect("input"), format!("input {i}"), "input {} untouched", i);
        }
        prop_assert!(temporaries(&d).is_empty(), "no temporary file left: {:?}", temporaries(&d));
        std::fs::remove_dir_all(&d).ok();
    }
}

#[test]
fn a_report_never_replaces_an_input_in_its_folder() {
    let d = scratch();
    let spec_path = d.join("rows.json");
    std::fs::write(&spec_path, "{}").expect("write");
    let out = OutputFolder::lock(&d, &[&spec_path]).expect("lock");
    let e = study::write_report(&[], &[], &out).unwrap_err();
    assert!(matches!(e, OutputError::OverwritesInput { .. }), "{e}");
    assert_eq!(std::fs::read_to_string(&spec_path).expect("read"), "{}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_spec_file_read_is_bounded() {
    let e = StudySpec::from_file("/dev/zero").unwrap_err();
    assert!(e.to_string().contains("MAX_SPEC_FILE_BYTES"), "{e}");
    let d = scratch();
    let big = d.join("big.json");
    std::fs::write(&big, vec![b' '; usize::try_from(study::MAX_SPEC_FILE_BYTES).expect("fits") + 1]).expect("write");
    let e = StudySpec::from_file(&big).unwrap_err();
    assert!(e.to_string().contains("MAX_SPEC_FILE_BYTES"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}
