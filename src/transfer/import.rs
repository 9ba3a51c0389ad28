//! Importing other programs' presets: 3D Slicer's volume-rendering presets (`presets.xml`,
//! `VolumeProperty` elements) and ParaView colormaps (JSON with `RGBPoints`).
//!
//! Slicer: `scalarOpacity` and `colorTransfer` are a count followed by (value, opacity) pairs and
//! (value, r, g, b) quadruples; Slicer's opacities are per unit distance set to the volume's
//! smallest spacing, the same "per voxel" meaning as ours, so they carry over unchanged.
//! `shade`, `ambient`, `diffuse`, `specular` and `specularPower` become the shading.
//! `gradientOpacity`, (|∇f|, factor) pairs, becomes the preset's gradient opacity (version 2)
//! unless it is 1 everywhere (as in every preset Slicer ships), when the description says that
//! nothing is lost.

use super::preset::{
    CameraSpec, Finite, PointSpec, Positive, Preset, RenderSpec, ShadingSpec, TfSpec, Unit,
};
use super::{GradientOpacity, GradientPoint};

/// Attributes of every `<TAG ...>` element in `xml`, in order (a minimal reader: no nesting,
/// entities `&amp; &lt; &gt; &quot; &apos;` decoded).
fn elements(xml: &str, tag: &str) -> Result<Vec<Vec<(String, String)>>, String> {
    let mut out = Vec::new();
    let open = format!("<{tag}");
    let mut rest = xml;
    while let Some(i) = rest.find(&open) {
        let after = &rest[i + open.len()..];
        let end = after
            .find('>')
            .ok_or_else(|| format!("<{tag}> element is not closed"))?;
        let body = after[..end].trim_end_matches('/');
        let mut attrs = Vec::new();
        let mut s = body.trim_start();
        while !s.is_empty() {
            let eq = s.find('=').ok_or_else(|| {
                format!(
                    "malformed attribute near '{}'",
                    s.chars().take(30).collect::<String>()
                )
            })?;
            let key = s[..eq].trim().to_string();
            let v = s[eq + 1..].trim_start();
            let quote = v
                .chars()
                .next()
                .filter(|c| *c == '"' || *c == '\'')
                .ok_or_else(|| format!("attribute '{key}' has no quoted value"))?;
            let close = v[1..]
                .find(quote)
                .ok_or_else(|| format!("attribute '{key}' is not closed"))?;
            let value = v[1..=close]
                .replace("&quot;", "\"")
                .replace("&apos;", "'")
                .replace("&lt;", "<")
                .replace("&gt;", ">")
                .replace("&amp;", "&");
            attrs.push((key, value));
            s = v[close + 2..].trim_start();
        }
        out.push(attrs);
        rest = &after[end..];
    }
    Ok(out)
}

/// A VTK-style list "N v1 v2 ... vN" split into tuples of `width`.
fn tuples(name: &str, s: &str, width: usize) -> Result<Vec<Vec<f64>>, String> {
    let nums: Vec<f64> = s
        .split_whitespace()
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| format!("{name}: '{t}' is not a number"))
        })
        .collect::<Result<_, _>>()?;
    let (&count, vals) = nums.split_first().ok_or_else(|| format!("{name}: empty"))?;
    if count.fract() != 0.0
        || count < 0.0
        || count as usize != vals.len()
        || vals.len() % width != 0
    {
        return Err(format!(
            "{name}: the count {count} does not match {} values in groups of {width}",
            vals.len()
        ));
    }
    if vals.iter().any(|v| !v.is_finite()) {
        return Err(format!("{name}: values must be finite"));
    }
    Ok(vals.chunks(width).map(<[f64]>::to_vec).collect())
}

/// Piecewise-linear interpolation in a sorted list of (x, values).
fn interp(table: &[Vec<f64>], x: f64, k: usize) -> f64 {
    let first = &table[0];
    if x <= first[0] {
        return first[k];
    }
    let last = &table[table.len() - 1];
    if x >= last[0] {
        return last[k];
    }
    let i = table.partition_point(|t| t[0] <= x);
    let (a, b) = (&table[i - 1], &table[i]);
    let w = if b[0] > a[0] {
        (x - a[0]) / (b[0] - a[0])
    } else {
        1.0
    };
    a[k] + (b[k] - a[k]) * w
}

/// The names of the `VolumeProperty` presets in a Slicer `presets.xml`.
pub fn slicer_names(xml: &str) -> Result<Vec<String>, String> {
    Ok(elements(xml, "VolumeProperty")?
        .into_iter()
        .filter_map(|a| a.into_iter().find(|(k, _)| k == "name").map(|(_, v)| v))
        .collect())
}

/// Import the Slicer preset called `name` from `presets.xml` text.
pub fn slicer_preset(xml: &str, name: &str) -> Result<Preset, String> {
    let all = elements(xml, "VolumeProperty")?;
    let attrs = all
        .into_iter()
        .find(|a| a.iter().any(|(k, v)| k == "name" && v == name))
        .ok_or_else(|| format!("no VolumeProperty named '{name}'"))?;
    let get = |k: &str| {
        attrs
            .iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.as_str())
    };
    let need = |k: &str| get(k).ok_or_else(|| format!("VolumeProperty '{name}': no {k}"));
    let mut opacity = tuples("scalarOpacity", need("scalarOpacity")?, 2)?;
    let mut color = tuples("colorTransfer", need("colorTransfer")?, 4)?;
    if opacity.is_empty() || color.is_empty() {
        return Err(format!("VolumeProperty '{name}': empty transfer function"));
    }
    opacity.sort_by(|a, b| a[0].total_cmp(&b[0]));
    color.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut xs: Vec<f64> = opacity.iter().chain(&color).map(|t| t[0]).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let unit = |v: f64| Unit(v.clamp(0.0, 1.0));
    let points = xs
        .iter()
        .map(|&x| PointSpec {
            value: Finite(x),
            color: Some([
                unit(interp(&color, x, 1)),
                unit(interp(&color, x, 2)),
                unit(interp(&color, x, 3)),
            ]),
            alpha: unit(interp(&opacity, x, 1)),
        })
        .collect();
    let num = |k: &str, default: f64| -> Result<f64, String> {
        match get(k) {
            None => Ok(default),
            Some(v) => v
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("VolumeProperty '{name}': {k} '{v}' is not a number")),
        }
    };
    let shading = ShadingSpec {
        enabled: num("shade", 0.0)? != 0.0,
        ambient: unit(num("ambient", 0.1)?),
        diffuse: unit(num("diffuse", 0.9)?),
        specular: unit(num("specular", 0.2)?),
        shininess: Positive(num("specularPower", 10.0)?.max(1e-3)),
        gradient_step: Positive(1.0),
        ..ShadingSpec::default()
    };
    // The gradient opacity: (|∇f|, factor) pairs; 1 everywhere is no gradient opacity.
    let gradient = match get("gradientOpacity") {
        None => None,
        Some(text) => {
            let pairs = tuples("gradientOpacity", text, 2)?;
            let points = pairs
                .iter()
                .map(|t| GradientPoint {
                    gradient: t[0].max(0.0),
                    factor: t[1].clamp(0.0, 1.0),
                })
                .collect();
            Some(
                GradientOpacity::new(points)
                    .map_err(|m| format!("VolumeProperty '{name}': gradientOpacity: {m}"))?,
            )
        }
    };
    let note = match &gradient {
        None => String::new(),
        Some(g) if g.is_identity() => {
            " Its gradient opacity is 1 at every gradient: nothing is lost.".to_string()
        }
        Some(g) => format!(
            " Its gradient opacity ({} points over |∇f| in data units per mm) is applied.",
            g.points.len()
        ),
    };
    let gradient_opacity = gradient.filter(|g| !g.is_identity()).unwrap_or_default();
    Ok(Preset {
        version: super::preset::version_for(&gradient_opacity, &super::Tf2d::default()),
        name: name.to_string(),
        description: format!("Imported from 3D Slicer's '{name}'.{note}"),
        dataset: None,
        render: RenderSpec::default(),
        transfer: TfSpec {
            kind: "lut".into(),
            colormap: None,
            points,
            color: None,
            density: None,
        },
        layers: Vec::new(),
        shading,
        camera: CameraSpec::default(),
        slices: None,
        gradient_opacity,
        tf2d: super::Tf2d::default(),
    })
}

/// A ParaView colormap: its name and (x, r, g, b) stops, x as in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct ParaviewColormap {
    pub name: String,
    pub stops: Vec<[f64; 4]>,
}

/// The colormaps with `RGBPoints` in a ParaView colormap JSON file (an array of objects, or one
/// object).
pub fn paraview_colormaps(json: &str) -> Result<Vec<ParaviewColormap>, String> {
    let v: serde_json::Value = serde_json::from_str(json)
        .map_err(|e| format!("line {}, column {}: {e}", e.line(), e.column()))?;
    let items = match v {
        serde_json::Value::Array(a) => a,
        o @ serde_json::Value::Object(_) => vec![o],
        _ => return Err("expected an array of colormaps".into()),
    };
    let mut out = Vec::new();
    for (i, item) in items.iter().enumerate() {
        let Some(points) = item.get("RGBPoints") else {
            continue;
        };
        let name = item
            .get("Name")
            .and_then(|n| n.as_str())
            .map_or_else(|| format!("colormap {i}"), str::to_string);
        let nums: Vec<f64> = points
            .as_array()
            .ok_or_else(|| format!("'{name}': RGBPoints is not an array"))?
            .iter()
            .map(|n| n.as_f64().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(|| format!("'{name}': RGBPoints holds a value that is not a number"))?;
        if nums.is_empty() || !nums.len().is_multiple_of(4) {
            return Err(format!(
                "'{name}': RGBPoints must hold groups of four numbers"
            ));
        }
        let mut stops: Vec<[f64; 4]> = nums.chunks(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
        stops.sort_by(|a, b| a[0].total_cmp(&b[0]));
        out.push(ParaviewColormap { name, stops });
    }
    Ok(out)
}

impl ParaviewColormap {
    /// Recolour a preset's control points: the colormap's x range is stretched over the points'
    /// value range, as ParaView maps a preset onto the data range.
    pub fn apply(&self, preset: &mut Preset) -> Result<(), String> {
        let pts = &mut preset.transfer.points;
        if pts.is_empty() {
            return Err("the preset has no transfer-function points to recolour".into());
        }
        let lo = pts.iter().map(|p| p.value.0).fold(f64::INFINITY, f64::min);
        let hi = pts
            .iter()
            .map(|p| p.value.0)
            .fold(f64::NEG_INFINITY, f64::max);
        let (x0, x1) = (self.stops[0][0], self.stops[self.stops.len() - 1][0]);
        let table: Vec<Vec<f64>> = self.stops.iter().map(|s| s.to_vec()).collect();
        for p in pts.iter_mut() {
            let t = if hi > lo {
                (p.value.0 - lo) / (hi - lo)
            } else {
                0.0
            };
            let x = x0 + t * (x1 - x0);
            p.color = Some([1, 2, 3].map(|k| Unit(interp(&table, x, k).clamp(0.0, 1.0))));
        }
        preset.transfer.colormap = None;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0"?>
<MRML>
  <VolumeProperty name="Test &amp; bone" shade="1" ambient="0.15" diffuse="0.8" specular="0.25" specularPower="12"
    scalarOpacity="6 -1000 0 200 0 1200 0.8"
    colorTransfer="8 -1000 0 0 0 1200 1 0.9 0.8" gradientOpacity="4 0 1 255 1"/>
  <VolumeProperty name="Other" scalarOpacity="4 0 0 10 1" colorTransfer="4 0 1 1 1"/>
</MRML>"#;

    #[test]
    fn slicer_lists_and_imports() {
        assert_eq!(slicer_names(XML).expect("names"), ["Test & bone", "Other"]);
        let p = slicer_preset(XML, "Test & bone").expect("import");
        let xs: Vec<f64> = p.transfer.points.iter().map(|q| q.value.0).collect();
        assert_eq!(xs, [-1000.0, 200.0, 1200.0]);
        let mid = p.transfer.points[1];
        assert_eq!(mid.alpha.0, 0.0);
        let c = mid.color.expect("colour");
        assert!((c[0].0 - 1200.0 / 2200.0).abs() < 1e-12);
        assert!(p.shading.enabled && (p.shading.ambient.0 - 0.15).abs() < 1e-12);
        assert!(
            p.description.contains("nothing is lost") && p.gradient_opacity.is_off(),
            "{}",
            p.description
        );
        assert_eq!(p.version, 1, "no gradient opacity: written as version 1");
        assert!(p.classification().is_ok());
    }

    #[test]
    fn slicer_gradient_opacity_is_imported_when_it_is_not_constant() {
        let xml = r#"<VolumeProperty name="Edges" scalarOpacity="4 0 0 10 1"
            colorTransfer="4 0 1 1 1" gradientOpacity="6 0 0 50 0.5 200 1"/>"#;
        let p = slicer_preset(xml, "Edges").expect("import");
        let g: Vec<(f64, f64)> = p
            .gradient_opacity
            .points
            .iter()
            .map(|q| (q.gradient, q.factor))
            .collect();
        assert_eq!(g, [(0.0, 0.0), (50.0, 0.5), (200.0, 1.0)]);
        assert_eq!(p.version, 2);
        assert!(p.description.contains("is applied"), "{}", p.description);
        assert_eq!(p.settings().gradient_opacity, p.gradient_opacity);
        let too_many = format!(
            r#"<VolumeProperty name="M" scalarOpacity="4 0 0 10 1" colorTransfer="4 0 1 1 1" gradientOpacity="18 {}"/>"#,
            (0..9)
                .map(|i| format!("{i} 0.5"))
                .collect::<Vec<_>>()
                .join(" ")
        );
        let err = slicer_preset(&too_many, "M").expect_err("nine points");
        assert!(err.contains("at most 8"), "{err}");
    }

    #[test]
    fn slicer_errors_name_the_problem() {
        assert!(
            slicer_preset(XML, "Missing")
                .expect_err("absent")
                .contains("no VolumeProperty")
        );
        let bad =
            r#"<VolumeProperty name="B" scalarOpacity="5 0 0 1 1" colorTransfer="4 0 1 1 1"/>"#;
        assert!(
            slicer_preset(bad, "B")
                .expect_err("count")
                .contains("count 5")
        );
        let bad =
            r#"<VolumeProperty name="B" scalarOpacity="4 0 x 1 1" colorTransfer="4 0 1 1 1"/>"#;
        assert!(slicer_preset(bad, "B").expect_err("nan").contains("'x'"));
        assert!(elements("<VolumeProperty name=\"x", "VolumeProperty").is_err());
    }

    #[test]
    fn paraview_colormap_recolours_points() {
        let json =
            r#"[{"Name": "Two", "ColorSpace": "RGB", "RGBPoints": [-1, 0, 0, 1, 1, 1, 0, 0]}]"#;
        let maps = paraview_colormaps(json).expect("parse");
        assert_eq!(maps[0].name, "Two");
        let mut p = slicer_preset(XML, "Test & bone").expect("import");
        maps[0].apply(&mut p).expect("apply");
        let first = p.transfer.points[0].color.expect("c");
        let last = p.transfer.points[2].color.expect("c");
        assert_eq!([first[0].0, first[2].0], [0.0, 1.0]);
        assert_eq!([last[0].0, last[2].0], [1.0, 0.0]);
        assert!(paraview_colormaps("[{\"RGBPoints\": [0, 1]}]").is_err());
        assert!(
            paraview_colormaps("{oops")
                .expect_err("json")
                .contains("line 1")
        );
    }
}
