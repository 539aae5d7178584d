#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Signed provenance (issue 26): an export of a one-word insertion in clip-f carries a C2PA
//! manifest signed by retake's local CA-issued certificate. An independent reader
//! (c2pa-python, in the tests' venv) validates it against that CA and finds the actions,
//! the synthetic ranges and the source's hash; one changed byte of the video is reported as
//! tampered; with the manifest, tags and record stripped, `verify` still finds the synthetic
//! ranges in the pixels. A certificate of the user's own (an organisation's CA, made here
//! with openssl) signs instead when given, and a key that is not its own is refused by name.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// The python of the tests' reader venv (installer/nle_venv.sh makes it; it has c2pa-python).
fn reader_python() -> PathBuf {
    let o = Command::new("bash")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/installer/nle_venv.sh"
        ))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    PathBuf::from(
        String::from_utf8_lossy(&o.stdout)
            .trim()
            .lines()
            .last()
            .unwrap(),
    )
}

/// c2pa-python's reading of `file`, trusting `ca`.
fn python_read(python: &Path, file: &Path, ca: &Path) -> Value {
    let o = Command::new(python)
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/c2pa/read_manifest.py"
        ))
        .arg(file)
        .arg(ca)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// `retake` with its own data folder (where the local signing identity lives).
fn retake_in(data: &Path) -> Command {
    let mut c = common::retake();
    c.env("XDG_DATA_HOME", data);
    c
}

fn verify(data: &Path, file: &Path, trust: &[&Path]) -> Value {
    let mut c = retake_in(data);
    c.arg("verify").arg(file).arg("--json");
    for t in trust {
        c.arg("--trust").arg(t);
    }
    let o = common::run(&mut c);
    assert!(o.status.success(), "{}", common::stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Flips one byte in the middle of the file's `mdat` box (the coded video and audio).
fn flip_a_media_byte(file: &Path) {
    let mut bytes = std::fs::read(file).unwrap();
    let mut at = 0usize;
    while at + 8 <= bytes.len() {
        let size = u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        if &bytes[at + 4..at + 8] == b"mdat" {
            let k = at + 8 + (size - 8) / 2;
            bytes[k] ^= 0x20;
            std::fs::write(file, bytes).unwrap();
            return;
        }
        assert!(size >= 8, "a 64-bit or open-ended box before mdat");
        at += size;
    }
    panic!("{}: no mdat box", file.display());
}

/// An organisation's CA and an ES256 signing certificate it issued (openssl).
fn organisation_identity(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let run = |args: &[&str]| {
        let o = Command::new("openssl")
            .args(args)
            .current_dir(dir)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "openssl {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    std::fs::write(
        dir.join("leaf.ext"),
        "basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\n\
         extendedKeyUsage=emailProtection\nsubjectKeyIdentifier=hash\n\
         authorityKeyIdentifier=keyid\n",
    )
    .unwrap();
    let new_key = |file: &str| {
        run(&[
            "ecparam",
            "-name",
            "prime256v1",
            "-genkey",
            "-noout",
            "-out",
            file,
        ])
    };
    new_key("org-ca.key");
    run(&[
        "req",
        "-x509",
        "-new",
        "-key",
        "org-ca.key",
        "-sha256",
        "-days",
        "30",
        "-subj",
        "/CN=Example Newsroom Root/O=Example Newsroom",
        "-addext",
        "basicConstraints=critical,CA:TRUE",
        "-addext",
        "keyUsage=critical,keyCertSign,cRLSign",
        "-out",
        "org-ca.pem",
    ]);
    new_key("org.key");
    run(&[
        "req",
        "-new",
        "-key",
        "org.key",
        "-subj",
        "/CN=Example Newsroom signer/O=Example Newsroom",
        "-out",
        "org.csr",
    ]);
    run(&[
        "x509",
        "-req",
        "-in",
        "org.csr",
        "-CA",
        "org-ca.pem",
        "-CAkey",
        "org-ca.key",
        "-CAcreateserial",
        "-days",
        "20",
        "-sha256",
        "-extfile",
        "leaf.ext",
        "-out",
        "org.pem",
    ]);
    let chain = format!(
        "{}{}",
        std::fs::read_to_string(dir.join("org.pem")).unwrap(),
        std::fs::read_to_string(dir.join("org-ca.pem")).unwrap()
    );
    std::fs::write(dir.join("org-chain.pem"), chain).unwrap();
    (
        dir.join("org-chain.pem"),
        dir.join("org.key"),
        dir.join("org-ca.pem"),
    )
}

#[test]
fn a_one_word_insertion_in_clip_f_is_signed_validated_and_found_when_stripped() {
    common::xdg_runtime();
    let dir = tempfile::tempdir().unwrap();
    let Some(project) = common::annotated("clip-f.mp4", dir.path()) else {
        eprintln!("SKIPPED: clip-f.mp4 is not in the media folder");
        return;
    };
    let data = dir.path().join("data");
    let text = common::media_text("clip-f.transcript.auto.txt").unwrap();
    let mut words: Vec<&str> = text.split_whitespace().collect();
    words.insert(words.len() / 2, "really");
    let edited = dir.path().join("edited.txt");
    std::fs::write(&edited, words.join(" ")).unwrap();
    let out = dir.path().join("out.mp4");
    let mut render = common::render_cmd(&project, &edited, &out);
    render.env("XDG_DATA_HOME", &data);
    let o = common::run(render.args(["--renderer", "transfer"]));
    assert!(o.status.success(), "{}", common::stderr(&o));
    let ca = data.join("retake/signing/ca.pem");
    assert!(ca.exists(), "the local CA is made on first use");
    let record: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out.provenance.json")).unwrap())
            .unwrap();
    let ranges = record["synthetic_ranges"].clone();
    assert!(!ranges.as_array().unwrap().is_empty(), "{record}");

    // retake's own reading.
    let v = verify(&data, &out, &[]);
    let c = &v["c2pa"];
    assert_eq!(
        (
            c["present"].clone(),
            c["valid"].clone(),
            c["trusted"].clone()
        ),
        (true.into(), true.into(), true.into()),
        "{c}"
    );
    assert_eq!(c["issuer"], "retake", "{c}");
    assert_eq!(c["synthetic_ranges"], ranges, "{c}");
    assert_eq!(c["source_sha256"], record["source"]["sha256"], "{c}");
    eprintln!(
        "verify: {} (mark matches: {})",
        c["finding"], c["mark_matches"]
    );
    assert_ne!(
        c["mark_matches"], false,
        "the pixels' payload is the manifest's: {v}"
    );
    assert!(c["mark_project_id"].is_u64(), "{c}");

    // The independent reader's.
    let python = reader_python();
    let r = python_read(&python, &out, &ca);
    eprintln!("c2pa-python {}: {}", r["sdk"], r["state"]);
    assert_eq!(r["state"], "Trusted", "{r}");
    assert_eq!(r["failures"], serde_json::json!([]), "{r}");
    let actions = r["actions"].as_array().unwrap();
    let edited_action = actions
        .iter()
        .find(|a| a["action"] == "c2pa.edited")
        .expect("c2pa.edited");
    assert_eq!(
        edited_action["digitalSourceType"],
        retake::engine::signing::SYNTHETIC_SOURCE_TYPE
    );
    let changes = edited_action["changes"].as_array().unwrap();
    assert_eq!(changes.len(), ranges.as_array().unwrap().len());
    assert_eq!(r["retake"]["synthetic_ranges"], ranges, "{r}");
    let source_sha = record["source"]["sha256"].as_str().unwrap();
    assert!(
        r["ingredients"][0]["instance_id"]
            .as_str()
            .unwrap()
            .ends_with(source_sha),
        "the source's hash is the ingredient's: {}",
        r["ingredients"]
    );
    assert_eq!(r["ingredients"][0]["relationship"], "parentOf");
    assert_eq!(
        r["soft_binding"]["alg"],
        retake::engine::signing::MARK_ALGORITHM
    );
    assert!(
        !r.to_string().contains("agreed to this edit"),
        "the consent text is not published"
    );

    // Another machine (no local CA): valid, from an unknown issuer.
    let elsewhere = verify(&dir.path().join("elsewhere"), &out, &[]);
    assert_eq!(elsewhere["c2pa"]["valid"], true, "{}", elsewhere["c2pa"]);
    assert_eq!(elsewhere["c2pa"]["trusted"], false);
    assert!(elsewhere["c2pa"]["finding"]
        .as_str()
        .unwrap()
        .contains("unknown issuer"));

    // One byte of the video changed: tampered, for both readers.
    let tampered = dir.path().join("tampered.mp4");
    std::fs::copy(&out, &tampered).unwrap();
    flip_a_media_byte(&tampered);
    let r = python_read(&python, &tampered, &ca);
    assert_eq!(r["state"], "Invalid", "{r}");
    assert!(
        r["failures"].to_string().contains("bmffHash.mismatch"),
        "{r}"
    );
    let v = verify(&data, &tampered, &[]);
    assert_eq!(v["c2pa"]["valid"], false, "{}", v["c2pa"]);
    assert!(
        v["c2pa"]["finding"]
            .as_str()
            .unwrap()
            .starts_with("tampered"),
        "{}",
        v["c2pa"]
    );

    // Manifest, tags and record stripped: the pixels still say which ranges are synthesized.
    let stripped = dir.path().join("stripped.mp4");
    let status = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-i"])
        .arg(&out)
        .args(["-map_metadata", "-1", "-c", "copy"])
        .arg(&stripped)
        .status()
        .unwrap();
    assert!(status.success());
    let v = verify(&data, &stripped, &[]);
    assert_eq!(v["c2pa"]["present"], false, "{}", v["c2pa"]);
    assert_eq!(v["metadata"]["synthetic_tag"], false);
    assert_eq!(v["watermarked"], true, "{v}");
    let found = v["synthetic_ranges"].as_array().unwrap();
    for want in ranges.as_array().unwrap() {
        let (a, b) = (want[0].as_f64().unwrap(), want[1].as_f64().unwrap());
        assert!(
            found
                .iter()
                .any(|f| f[0].as_f64().unwrap() < b && f[1].as_f64().unwrap() > a),
            "range {a:.2}–{b:.2} s not found in the stripped file: {found:?}"
        );
    }

    // The user's own certificate.
    let (chain, key, org_ca) = organisation_identity(dir.path());
    let org_out = dir.path().join("org.mp4");
    let mut render = common::render_cmd(&project, &edited, &org_out);
    render.env("XDG_DATA_HOME", &data);
    render.args(["--renderer", "transfer"]);
    let o = common::run(
        render
            .arg("--sign-cert")
            .arg(&chain)
            .arg("--sign-key")
            .arg(&key),
    );
    assert!(o.status.success(), "{}", common::stderr(&o));
    let v = verify(&data, &org_out, &[&org_ca]);
    assert_eq!(v["c2pa"]["trusted"], true, "{}", v["c2pa"]);
    assert_eq!(v["c2pa"]["issuer"], "Example Newsroom", "{}", v["c2pa"]);
    let v = verify(&data, &org_out, &[]);
    assert!(
        v["c2pa"]["finding"]
            .as_str()
            .unwrap()
            .contains("unknown issuer"),
        "{}",
        v["c2pa"]
    );
    assert_eq!(python_read(&python, &org_out, &org_ca)["state"], "Trusted");

    // A key that is not the certificate's is refused by name, before anything is written.
    let wrong = dir.path().join("wrong.mp4");
    let mut render = common::render_cmd(&project, &edited, &wrong);
    render.env("XDG_DATA_HOME", &data);
    let signer_key = data.join("retake/signing/signer.key");
    let o = common::run(
        render
            .arg("--sign-cert")
            .arg(&chain)
            .arg("--sign-key")
            .arg(&signer_key),
    );
    assert!(!o.status.success());
    let err = common::stderr(&o);
    assert!(
        err.contains("signer.key") && err.contains("does not belong"),
        "{err}"
    );
    assert!(!wrong.exists());
}
