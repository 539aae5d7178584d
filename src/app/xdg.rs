//! The user's XDG base folders (config, state), as the XDG Base Directory spec resolves
//! them: the variable when it holds an absolute path, else the default under `$HOME`.

use std::path::PathBuf;

/// `$var` if absolute, else `$HOME/home_default`; `None` without either.
pub fn base_dir(var: &str, home_default: &str) -> Option<PathBuf> {
    std::env::var_os(var)
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(home_default)))
}
