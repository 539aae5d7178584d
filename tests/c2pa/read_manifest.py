"""Reads an MP4's C2PA manifest with c2pa-python (an independent reader of what retake
signs) and prints what the tests check, as JSON: the validation state against the given
trust anchor, the failure codes, the actions, retake's synthetic ranges and the source
ingredient.

    python read_manifest.py FILE.mp4 CA.pem
"""

import json
import sys

import c2pa


def main() -> int:
    path, anchor = sys.argv[1], sys.argv[2]
    with open(anchor, encoding="utf-8") as f:
        ca = f.read()
    settings = c2pa.Settings.from_dict(
        {"trust": {"user_anchors": ca}, "verify": {"verify_trust": True}}
    )
    context = c2pa.Context(settings)
    out = {"sdk": c2pa.sdk_version()}
    try:
        with open(path, "rb") as stream:
            reader = c2pa.Reader("video/mp4", stream, context=context)
            out["state"] = reader.get_validation_state()
            results = reader.get_validation_results() or {}
            active = results.get("activeManifest", {})
            out["failures"] = [s.get("code") for s in active.get("failure", [])]
            store = json.loads(reader.json())
    except c2pa.C2paError as e:
        out["error"] = f"{type(e).__name__}: {e}"
        print(json.dumps(out))
        return 0
    manifest = store["manifests"][store["active_manifest"]]
    out["signature"] = manifest.get("signature_info", {})
    out["ingredients"] = manifest.get("ingredients", [])
    for a in manifest.get("assertions", []):
        label = a.get("label", "")
        if label.startswith("c2pa.actions"):
            out["actions"] = a["data"]["actions"]
        elif label == "org.retake.synthetic":
            out["retake"] = a["data"]
        elif label.startswith("c2pa.soft-binding"):
            out["soft_binding"] = a["data"]
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
