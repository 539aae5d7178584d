//! Where retake's run-time data is: the face models, the ONNX Runtime library, the
//! PocketSphinx en-us model, the Whisper models and the trainer's sources. One resolver, in
//! this order:
//!
//! 1. `RETAKE_DATA_DIR`: one folder in the installed layout (`face/`, `onnxruntime/`,
//!    `pocketsphinx/`, `whisper/`, `model_training/`, `installer/`).
//! 2. The installed package: the executable is `PREFIX/bin/retake` and
//!    `PREFIX/share/retake/` holds [`INSTALLED_MARKER`] (`/usr` for the .deb; also a tree
//!    unpacked with `dpkg-deb -x`). Arch-independent data lives in `PREFIX/share/retake/`,
//!    the ONNX Runtime library in `PREFIX/lib/retake/`. A packaged binary never looks
//!    further: not into the build tree, not into the current folder.
//! 3. A development checkout: the first ancestor of the executable that holds
//!    `installer/setup.sh`, else the source tree this was built from; the files are where
//!    `make setup` puts them (`models/…`, the PocketSphinx sdist in `.venv/`).
//!
//! A missing file is reported with its path and what should have provided it
//! ([`Layout::remedy`]).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The file in `PREFIX/share/retake/` that marks an installed layout (written by
/// `installer/make-deb.sh`; holds the package version).
pub const INSTALLED_MARKER: &str = "data-layout";

/// ONNX Runtime's library file name (the onnxruntime==1.32.0 wheel's).
pub const ORT_LIBRARY: &str = "libonnxruntime.so.1.32.0";

/// Which of the three places the data comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// `RETAKE_DATA_DIR`.
    Env(PathBuf),
    /// An installed package under this prefix (`/usr`).
    Installed(PathBuf),
    /// A development checkout at this root.
    Checkout(PathBuf),
}

/// The resolved data locations.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    pub origin: Origin,
    /// Folder with `face_detection_short_range.onnx` and `face_landmark.onnx`.
    pub face_models: PathBuf,
    /// `libonnxruntime.so.1.32.0`.
    pub ort_dylib: PathBuf,
    /// The PocketSphinx model folder (holding `en-us/`).
    pub pocketsphinx: PathBuf,
    /// Folder of Whisper models (`<name>/model.bin` …).
    pub whisper: PathBuf,
    /// The trainer's `model_training/` folder (holding `src/retake_train`).
    pub model_training: PathBuf,
    /// The script that makes the training venv (`installer/train_venv.sh`).
    pub train_venv_script: PathBuf,
}

/// The user's data folder for retake: `$XDG_DATA_HOME/retake`, else
/// `~/.local/share/retake` (empty variables count as unset); `None` when neither is set.
/// Holds the signing identity, the installed mouth prior and the editor's projects.
pub fn user_data_dir() -> Option<PathBuf> {
    let var = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
    var("XDG_DATA_HOME")
        .map(PathBuf::from)
        .or_else(|| var("HOME").map(|h| PathBuf::from(h).join(".local/share")))
        .map(|base| base.join("retake"))
}

impl Layout {
    /// The process's layout (resolved once).
    pub fn get() -> &'static Layout {
        static LAYOUT: OnceLock<Layout> = OnceLock::new();
        LAYOUT.get_or_init(|| {
            let exe = std::env::current_exe().ok();
            Self::resolve(
                std::env::var_os("RETAKE_DATA_DIR").map(PathBuf::from),
                exe.as_deref(),
            )
        })
    }

    /// The layout for a given `RETAKE_DATA_DIR` and executable path (pure but for the file
    /// checks that find an installed prefix or a checkout).
    pub fn resolve(data_dir: Option<PathBuf>, exe: Option<&Path>) -> Layout {
        if let Some(dir) = data_dir.filter(|d| !d.as_os_str().is_empty()) {
            return Self::in_one_folder(Origin::Env(dir.clone()), &dir, &dir);
        }
        if let Some(prefix) = exe.and_then(installed_prefix) {
            let share = prefix.join("share/retake");
            let lib = prefix.join("lib/retake");
            return Self::in_one_folder(Origin::Installed(prefix), &share, &lib);
        }
        let root = exe
            .and_then(checkout_above)
            .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")));
        Self::checkout(root)
    }

    fn in_one_folder(origin: Origin, share: &Path, lib: &Path) -> Layout {
        Layout {
            origin,
            face_models: share.join("face"),
            ort_dylib: lib.join("onnxruntime").join(ORT_LIBRARY),
            pocketsphinx: share.join("pocketsphinx"),
            whisper: share.join("whisper"),
            model_training: share.join("model_training"),
            train_venv_script: share.join("installer/train_venv.sh"),
        }
    }

    fn checkout(root: PathBuf) -> Layout {
        let models = root.join("models");
        // The sdist's model folder, found by build.rs; a checkout other than the one built
        // from keeps its own copy at the same place under its `.venv/`.
        let built = PathBuf::from(env!("RETAKE_PS_MODEL"));
        let pocketsphinx = match built.strip_prefix(env!("CARGO_MANIFEST_DIR")) {
            Ok(rel) => root.join(rel),
            Err(_) => built,
        };
        Layout {
            face_models: models.join("face"),
            ort_dylib: models
                .join("onnxruntime/onnxruntime/capi")
                .join(ORT_LIBRARY),
            pocketsphinx,
            whisper: models.join("whisper"),
            model_training: root.join("model_training"),
            train_venv_script: root.join("installer/train_venv.sh"),
            origin: Origin::Checkout(root),
        }
    }

    /// What should have provided a missing file, as the end of an error message.
    pub fn remedy(&self) -> String {
        match &self.origin {
            Origin::Env(dir) => format!(
                "RETAKE_DATA_DIR ({}) should hold it, in the installed layout (docs/packaging.md)",
                dir.display()
            ),
            Origin::Installed(_) => "the retake package installs it; reinstall the package \
                 (`sudo apt-get install --reinstall retake`)"
                .to_string(),
            Origin::Checkout(_) => "set-up makes it: run `make setup` (installer/setup.sh)".into(),
        }
    }

    /// Every data location, one per line (what `retake data` prints; the packaging test
    /// checks the origin line).
    pub fn describe(&self) -> String {
        let origin = match &self.origin {
            Origin::Env(d) => format!("RETAKE_DATA_DIR {}", d.display()),
            Origin::Installed(p) => format!("installed under {}", p.display()),
            Origin::Checkout(r) => format!("development checkout {}", r.display()),
        };
        format!(
            "data: {origin}\nface models: {}\nonnx runtime: {}\npocketsphinx: {}\nwhisper: {}\nmodel_training: {}",
            self.face_models.display(),
            self.ort_dylib.display(),
            self.pocketsphinx.display(),
            self.whisper.display(),
            self.model_training.display()
        )
    }
}

/// `PREFIX` when `exe` is `PREFIX/bin/retake…` and `PREFIX/share/retake/` is marked.
fn installed_prefix(exe: &Path) -> Option<PathBuf> {
    let bin = exe.parent()?;
    if bin.file_name()? != "bin" {
        return None;
    }
    let prefix = bin.parent()?;
    prefix
        .join("share/retake")
        .join(INSTALLED_MARKER)
        .is_file()
        .then(|| prefix.to_path_buf())
}

/// The first of the executable's ancestors (up to `target/<profile>/deps/..`) that is a
/// retake checkout.
fn checkout_above(exe: &Path) -> Option<PathBuf> {
    exe.ancestors()
        .skip(1)
        .take(4)
        .find(|d| d.join("installer/setup.sh").is_file() && d.join("Cargo.toml").is_file())
        .map(Path::to_path_buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_dir_wins_and_holds_everything() {
        let l = Layout::resolve(Some("/opt/rd".into()), Some(Path::new("/usr/bin/retake")));
        assert_eq!(l.origin, Origin::Env("/opt/rd".into()));
        assert_eq!(l.face_models, Path::new("/opt/rd/face"));
        assert_eq!(
            l.ort_dylib,
            Path::new("/opt/rd/onnxruntime").join(ORT_LIBRARY)
        );
        assert_eq!(l.pocketsphinx, Path::new("/opt/rd/pocketsphinx"));
        assert!(l.remedy().contains("/opt/rd"));
    }

    #[test]
    fn a_marked_prefix_is_installed_and_never_falls_back() {
        let t = tempfile::tempdir().unwrap();
        let share = t.path().join("usr/share/retake");
        std::fs::create_dir_all(&share).unwrap();
        let exe = t.path().join("usr/bin/retake");
        // Unmarked: not an installed layout.
        let unmarked = Layout::resolve(None, Some(&exe));
        assert!(matches!(unmarked.origin, Origin::Checkout(_)));
        std::fs::write(share.join(INSTALLED_MARKER), "0.1.0\n").unwrap();
        let l = Layout::resolve(None, Some(&exe));
        assert_eq!(l.origin, Origin::Installed(t.path().join("usr")));
        assert_eq!(l.face_models, share.join("face"));
        assert_eq!(
            l.ort_dylib,
            t.path()
                .join("usr/lib/retake/onnxruntime")
                .join(ORT_LIBRARY)
        );
        for p in [&l.face_models, &l.ort_dylib, &l.pocketsphinx, &l.whisper] {
            assert!(
                p.starts_with(t.path()),
                "{} outside the prefix",
                p.display()
            );
        }
        assert!(l.remedy().contains("reinstall"));
    }

    #[test]
    fn a_checkout_binary_finds_its_checkout() {
        let t = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(t.path().join("installer")).unwrap();
        std::fs::write(t.path().join("installer/setup.sh"), "").unwrap();
        std::fs::write(t.path().join("Cargo.toml"), "").unwrap();
        let exe = t.path().join("target/release/retake");
        let l = Layout::resolve(None, Some(&exe));
        assert_eq!(l.origin, Origin::Checkout(t.path().to_path_buf()));
        assert_eq!(l.face_models, t.path().join("models/face"));
        if env!("RETAKE_PS_MODEL").starts_with(env!("CARGO_MANIFEST_DIR")) {
            assert!(l.pocketsphinx.starts_with(t.path()));
        }
        assert!(l.remedy().contains("make setup"));
    }
}
