//! The WGSL sources of `assets/shaders/`, compiled into the binary so an installed retake
//! needs no asset folder. A unit test validates each with naga.

/// The face layer: `vs_mesh`, `fs_shaded`, `fs_transfer`.
pub const FACE: &str = include_str!("../../assets/shaders/face.wgsl");
/// Mask and composite: `vs_mask`, `fs_blend`, `fs_mask`.
pub const MASK_BLEND: &str = include_str!("../../assets/shaders/mask_blend.wgsl");

/// Every shader with its file name, for validation and error messages.
pub const ALL: [(&str, &str); 2] = [("face.wgsl", FACE), ("mask_blend.wgsl", MASK_BLEND)];

#[cfg(test)]
mod tests {
    use super::*;

    fn validate(name: &str, src: &str) -> naga::Module {
        let module = naga::front::wgsl::parse_str(src)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
        module
    }

    #[test]
    fn every_shader_validates_and_has_its_entry_points() {
        let expected: [&[&str]; 2] = [
            &["vs_mesh", "fs_shaded", "fs_transfer"],
            &["vs_mask", "fs_blend", "fs_mask"],
        ];
        for ((name, src), entries) in ALL.iter().zip(expected) {
            let module = validate(name, src);
            let got: Vec<&str> = module
                .entry_points
                .iter()
                .map(|e| e.name.as_str())
                .collect();
            for e in entries {
                assert!(got.contains(e), "{name}: no entry point {e} (has {got:?})");
            }
        }
    }

    #[test]
    fn validation_catches_a_broken_shader() {
        let broken = FACE.replace("return vec4<f32>(c, 1.0);", "return c;");
        let module = naga::front::wgsl::parse_str(&broken);
        let invalid = match module {
            Err(_) => true,
            Ok(m) => naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&m)
            .is_err(),
        };
        assert!(
            invalid,
            "a fragment returning vec3 for a vec4 target passed validation"
        );
    }
}
