//! Clip planes and their caps: exact against closed forms (a clipped box, a clipped sphere, a
//! capped cut; the CPU reference and the GPU ray caster), every GPU method against the f64
//! reference on the CT and an MRI head, empty-space skipping exact with them, presets and the
//! command line.

mod common;

use glam::DVec3;
use voxview::camera::OrbitCamera;
use voxview::cpu::{self, Analytic, Scene};
use voxview::method::Method;
use voxview::render::{BoxGeometry, Clip, ClipPlane, RenderSettings, Shading};
use voxview::transfer::preset::Preset;
use voxview::transfer::{Classification, ControlPoint, IsoLayer, TransferFunction};
use voxview::volume::phantom::Sphere;

/// The interval of a line o + t d (t ≥ 0) inside the box [lo, hi] and the half-spaces n·p ≤ d
/// (Liang–Barsky, written apart from the renderer's clipping on purpose), and whether it starts
/// on one of the planes (strictly past the box's entry).
fn clipped_interval(
    o: DVec3,
    d: DVec3,
    lo: DVec3,
    hi: DVec3,
    planes: &[ClipPlane],
) -> Option<(f64, f64, bool)> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < lo[a] || o[a] > hi[a] {
                return None;
            }
            continue;
        }
        let (mut ta, mut tb) = ((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
    }
    let mut on_plane = false;
    for p in planes {
        let n = DVec3::from_array(p.normal);
        let (nd, no) = (n.dot(d), n.dot(o));
        if nd == 0.0 {
            if no > p.d {
                return None;
            }
            continue;
        }
        let t = (p.d - no) / nd;
        if nd < 0.0 {
            if t > t0 {
                t0 = t;
                on_plane = true;
            }
        } else {
            t1 = t1.min(t);
        }
    }
    (t1 > t0).then_some((t0, t1, on_plane))
}

/// A TF of one colour rising from transparent at value 0 to `alpha` at 1 (the sphere phantom's
/// inside).
fn ramp(c: [f64; 3], alpha: f64) -> Classification {
    let point = |value, alpha| ControlPoint {
        value,
        color: c,
        alpha,
    };
    Classification::Lut(
        TransferFunction::new(vec![point(0.0, 0.0), point(1.0, alpha)]).expect("tf"),
    )
}

fn oblique() -> OrbitCamera {
    OrbitCamera {
        azimuth_deg: 37.0,
        elevation_deg: 21.0,
        distance: 2.5,
        ..OrbitCamera::default()
    }
}

/// Two planes through the box (normals not unit, to check the scaling): a wedge.
fn wedge(half: DVec3) -> Vec<ClipPlane> {
    vec![
        ClipPlane {
            normal: [0.6, -1.0, 1.6],
            d: 0.3 * half.x,
        },
        ClipPlane {
            normal: [-1.0, 0.2, 0.1],
            d: 0.25 * half.x,
        },
    ]
}

#[test]
fn clip_planes_cut_a_box_and_a_sphere_as_the_closed_form() {
    // A homogeneous box: the clipped chord exactly.
    let geometry = BoxGeometry::new([40, 30, 20], DVec3::new(1.0, 1.5, 2.0));
    let (c, alpha) = ([0.9, 0.6, 0.3], 0.02);
    let sigma = -(1.0f64 - alpha).ln() / geometry.voxel();
    let sampler = Analytic {
        field: &common::Constant,
        exact_gradient: true,
    };
    let (w, h) = (24, 18);
    let down = OrbitCamera {
        elevation_deg: 90.0,
        distance: 2.5,
        orthographic: true,
        ..OrbitCamera::default()
    };
    let planes = wedge(geometry.half);
    let mut worst = 0.0f64;
    for step in [1.0, 0.37, 3.0] {
        for cam in [down, oblique()] {
            let s = RenderSettings {
                clip: Clip {
                    planes: planes.clone(),
                    cap: false,
                },
                ..common::deterministic(common::one_colour(c, alpha, 1.0), step)
            };
            let img = cpu::render(
                &sampler,
                &Scene {
                    geometry,
                    range: [0.0, 1.0],
                    settings: &s,
                    camera: &cam,
                },
                w,
                h,
            );
            let frame = cam.frame(geometry.radius(), w, h);
            let (mut hits, mut cut) = (0, 0);
            for y in 0..h {
                for x in 0..w {
                    let ray = frame.ray(f64::from(x) + 0.5, f64::from(y) + 0.5, w, h);
                    let len = clipped_interval(
                        ray.origin,
                        ray.dir,
                        -geometry.half,
                        geometry.half,
                        &planes,
                    )
                    .map_or(0.0, |(a, b, _)| b - a);
                    let whole =
                        clipped_interval(ray.origin, ray.dir, -geometry.half, geometry.half, &[])
                            .map_or(0.0, |(a, b, _)| b - a);
                    hits += usize::from(len > 0.0);
                    cut += usize::from(whole - len > 2.0);
                    let exact = common::over_background(c, s.background, (-sigma * len).exp());
                    let px = img.pixels[(y * w + x) as usize];
                    for (p, e) in px.iter().zip(&exact).take(3) {
                        worst = worst.max((p - e).abs() / e);
                    }
                }
            }
            assert!(
                hits > 20 && cut > 20,
                "the planes cut the box in view: {hits} hit, {cut} cut"
            );
        }
    }
    eprintln!("clipped box: worst relative error {worst:e}");
    assert!(worst <= 1e-6, "worst relative error {worst:e}");

    // A sphere (value 1 inside, 0 outside) cut by a plane: the chord through the sphere's kept
    // part. The plane's end is exact; a segment across the sphere's surface is sampled once
    // (all or nothing), so each surface crossing may be off by up to one step.
    let geometry = BoxGeometry::new([64; 3], DVec3::splat(2.0 / 64.0));
    let radius = 0.8;
    let sphere = Sphere { radius };
    let sampler = Analytic {
        field: &sphere,
        exact_gradient: true,
    };
    let (c, alpha) = ([0.9, 0.6, 0.3], 0.05);
    let sigma = -(1.0f64 - alpha).ln() / geometry.voxel();
    let step = 0.1;
    let dt = step * geometry.voxel();
    let planes = vec![ClipPlane {
        normal: [1.0, 1.0, 0.0],
        d: 0.2 * 2f64.sqrt(),
    }];
    let s = RenderSettings {
        clip: Clip {
            planes: planes.clone(),
            cap: false,
        },
        ..common::deterministic(ramp(c, alpha), step)
    };
    let (w, h) = (40, 40);
    let cam = oblique();
    let img = cpu::render(
        &sampler,
        &Scene {
            geometry,
            range: [0.0, 1.0],
            settings: &s,
            camera: &cam,
        },
        w,
        h,
    );
    let frame = cam.frame(geometry.radius(), w, h);
    let (mut worst, mut shortened) = (0.0f64, 0);
    for y in 0..h {
        for x in 0..w {
            let ray = frame.ray(f64::from(x) + 0.5, f64::from(y) + 0.5, w, h);
            // The line's interval inside the sphere.
            let b = ray.origin.dot(ray.dir);
            let disc = b * b - (ray.origin.length_squared() - radius * radius);
            let (chord, whole, crossings) = if disc > 0.0 {
                let (s0, s1) = (-b - disc.sqrt(), -b + disc.sqrt());
                match clipped_interval(ray.origin, ray.dir, -geometry.half, geometry.half, &planes)
                {
                    Some((a, e, _)) => {
                        let (lo, hi) = (a.max(s0), e.min(s1));
                        let k = u32::from(s0 > a) + u32::from(s1 < e);
                        ((hi - lo).max(0.0), s1 - s0, k)
                    }
                    None => (0.0, s1 - s0, 0),
                }
            } else {
                (0.0, 0.0, 0)
            };
            shortened += usize::from(whole - chord > 20.0 * dt);
            let px = img.pixels[(y * w + x) as usize];
            let len = common::depth(px[0], c[0], s.background[0], sigma);
            let err = (len - chord).abs();
            let bound = f64::from(crossings) * dt + 1e-9;
            assert!(
                err <= bound,
                "pixel ({x}, {y}): chord {len} against {chord} (bound {bound})"
            );
            worst = worst.max(err / dt);
        }
    }
    eprintln!("clipped sphere: worst chord error {worst:.3} steps, {shortened} chords cut");
    assert!(shortened > 100, "the plane cuts the sphere in view");
}

/// The closed form of a capped homogeneous medium: the cap (innermost layer, then the TF's
/// colour with its per-voxel opacity, both shaded with the plane's normal) over the clipped
/// chord's emission–absorption (colour `medium`) over the background.
#[allow(clippy::too_many_arguments)]
fn capped(
    c: [f64; 3],
    medium: [f64; 3],
    alpha: f64,
    layer: Option<&IsoLayer>,
    shade: impl Fn([f64; 3]) -> [f64; 3],
    tr: f64,
    on_plane: bool,
    bg: [f64; 3],
) -> [f64; 3] {
    let mut surfaces = Vec::new();
    if on_plane {
        if let Some(l) = layer {
            surfaces.push((shade(l.color), l.opacity));
        }
        surfaces.push((shade(c), alpha));
    }
    surfaces.push((medium, 1.0 - tr));
    let (mut col, mut a) = ([0.0; 3], 0.0);
    for (rgb, o) in surfaces {
        let wgt = (1.0 - a) * o;
        for k in 0..3 {
            col[k] += wgt * rgb[k];
        }
        a += wgt;
    }
    std::array::from_fn(|k| col[k] + (1.0 - a) * bg[k])
}

#[test]
fn a_cap_closes_the_cut_as_the_closed_form_in_the_reference_and_on_the_gpu() {
    let v = common::constant_box();
    let geo = BoxGeometry::of(&v);
    let (c, alpha) = ([0.9, 0.6, 0.3], 0.05);
    let sigma = -(1.0f64 - alpha).ln() / geo.voxel();
    let layer = IsoLayer {
        value: 100.0,
        color: [0.2, 0.9, 0.4],
        opacity: 0.7,
    };
    let cam = OrbitCamera {
        azimuth_deg: 37.0,
        elevation_deg: -52.0,
        ..OrbitCamera::default()
    };
    let (w, h) = (64, 48);
    let frame = cam.frame(geo.radius(), w, h);
    // Two planes facing the camera, tilted apart: two cut faces in view, and an edge between.
    let toward = |v: DVec3, d: f64| ClipPlane {
        normal: (-frame.forward + v).to_array(),
        d,
    };
    let planes = vec![
        toward(0.5 * frame.right.normalize(), 0.1 * geo.half.x),
        toward(-0.4 * frame.up.normalize(), 0.2 * geo.half.x),
    ];
    for (layers, shaded) in [(false, false), (true, false), (true, true)] {
        let mut s = RenderSettings {
            clip: Clip {
                planes: planes.clone(),
                cap: true,
            },
            ..common::deterministic(common::one_colour(c, alpha, 0.0), 0.25)
        };
        if layers {
            s.layers = vec![
                layer,
                IsoLayer {
                    value: 50.0,
                    ..layer
                },
            ];
            s.layers[1].color = [1.0, 0.0, 0.0];
        }
        s.shading = Shading {
            enabled: shaded,
            ..Shading::default()
        };
        let sh = s.shading;
        let (mut capped_px, mut rows) = (0, Vec::new());
        for i in 0..w * h {
            let ray = frame.ray(f64::from(i % w) + 0.5, f64::from(i / w) + 0.5, w, h);
            let (len, on_plane, n) =
                match clipped_interval(ray.origin, ray.dir, -geo.half, geo.half, &planes) {
                    Some((a, b, on)) => {
                        // The entry plane: the one whose crossing is the interval's start.
                        let n = planes
                            .iter()
                            .map(|p| {
                                let n = DVec3::from_array(p.normal);
                                (n, (p.d - n.dot(ray.origin)) / n.dot(ray.dir))
                            })
                            .min_by(|x, y| (x.1 - a).abs().total_cmp(&(y.1 - a).abs()))
                            .map_or(DVec3::Z, |(n, _)| n.normalize());
                        (b - a, on, n)
                    }
                    None => (0.0, false, DVec3::Z),
                };
            capped_px += usize::from(on_plane);
            let cos = n.dot(-ray.dir).abs();
            let shade = |rgb: [f64; 3]| {
                if shaded {
                    rgb.map(|x| {
                        x * (sh.ambient + sh.diffuse * cos) + sh.specular * cos.powf(sh.shininess)
                    })
                } else {
                    rgb
                }
            };
            // A constant volume has no gradient: shaded as facing the light.
            let medium = if shaded {
                c.map(|x| x * (sh.ambient + sh.diffuse))
            } else {
                c
            };
            let rgb = capped(
                c,
                medium,
                alpha,
                layers.then_some(&layer),
                shade,
                (-sigma * len).exp(),
                on_plane,
                s.background,
            );
            rows.push([rgb[0], rgb[1], rgb[2], 0.0]);
        }
        assert!(capped_px > 300, "{capped_px} pixels see a cut face");
        let truth = common::reference(&v, &s, &cam, (w, h));
        let worst = truth
            .pixels
            .iter()
            .zip(&rows)
            .flat_map(|(p, e)| (0..3).map(move |k| (p[k] - e[k]).abs()))
            .fold(0.0f64, f64::max);
        let gpu = common::render(&v, Method::Raycast, &s, &cam, (w, h));
        let (rmse, max) = common::lsb(&rows, &gpu.pixels);
        eprintln!(
            "cap (layers {layers}, shaded {shaded}): reference worst {worst:e}, GPU RMSE {rmse:.4} LSB, max {max:.3}"
        );
        assert!(worst <= 1e-9, "reference off the closed form by {worst:e}");
        assert!(rmse <= 1.0, "GPU RMSE {rmse} LSB (max {max})");
        // Without the cap the cut face is open: the image differs where it was capped.
        let open = common::reference(
            &v,
            &RenderSettings {
                clip: Clip {
                    cap: false,
                    ..s.clip.clone()
                },
                ..s.clone()
            },
            &cam,
            (w, h),
        );
        let closed: Vec<[f32; 4]> = truth.pixels.iter().map(|p| p.map(|x| x as f32)).collect();
        let (_, diff) = common::lsb(&open.pixels, &closed);
        assert!(
            diff > 1.0,
            "the cap changes the image by {diff} LSB at most (far above the tolerances)"
        );
    }
}

/// Per case: one oblique plane through the middle, capped, and a wedge of two planes, open.
fn clips(half: DVec3) -> [Clip; 2] {
    [
        Clip {
            planes: vec![ClipPlane {
                normal: [0.3, 1.0, -0.2],
                d: 0.1 * half.y,
            }],
            cap: true,
        },
        Clip {
            planes: wedge(half),
            cap: false,
        },
    ]
}

fn cases() -> Vec<common::Case> {
    common::preset_cases(&[
        "cranium/ct-bone.toml",
        "cranium/two-iso-surfaces.toml",
        "ch2/mri-head.toml",
    ])
}

#[test]
fn every_gpu_method_clips_and_caps_as_the_reference_does() {
    let check = common::Check {
        correct_path: false,
        slicing: true,
        min_changed: 50,
    };
    for (v, s, cam, name) in cases() {
        for clip in clips(BoxGeometry::of(&v).half) {
            let tag = format!("{name} cap {}", clip.cap);
            let cut = RenderSettings { clip, ..s.clone() };
            common::assert_like_reference(&v, &s, &cut, &cam, (64, 64), &tag, &check);
        }
    }
}

#[test]
fn skipping_stays_exact_with_clip_planes_and_caps() {
    for (v, s, cam, name) in cases() {
        let (mut plain, mut skip) = (common::scene(&v), common::scene(&v));
        for clip in clips(BoxGeometry::of(&v).half) {
            let tag = format!("{name} cap {}", clip.cap);
            let s = RenderSettings { clip, ..s.clone() };
            common::assert_skipping_exact(&mut plain, &mut skip, &s, &cam, &tag);
        }
    }
}

#[test]
fn presets_keep_clip_planes_and_refuse_bad_ones() {
    let p = common::preset("cranium/ct-bone.toml");
    let mut s = p.settings();
    assert!(s.clip.is_empty(), "shipped presets clip nothing");
    assert!(
        !p.to_toml().expect("toml").contains("clip"),
        "no clip table written when none is set"
    );
    s.clip = clips(DVec3::ONE)[0].clone();
    s.clip.planes.extend(wedge(DVec3::ONE));
    let q = Preset::from_settings("cut", p.method(), &s, &p.camera(), None);
    let text = q.to_toml().expect("toml");
    let back = Preset::parse(&text, std::path::Path::new("cut.toml")).expect("parse");
    assert_eq!(back.settings().clip, s.clip);
    let one = "[[render.clip.planes]]\nnormal = [1.0, 0.0, 0.0]\nd = 0.0\n";
    for (bad, what) in [
        (
            "[render.clip]\ncap = true\n[[render.clip.planes]]\nnormal = [0.0, 0.0, 0.0]\nd = 1.0"
                .to_string(),
            "field 'render.clip': clip plane 1: clip plane [0.0, 0.0, 0.0]: the normal must not be zero",
        ),
        (
            "[[render.clip.planes]]\nnormal = [1.0, 0.0, 0.0]\nd = nan".to_string(),
            "must be finite",
        ),
        (
            one.repeat(7),
            "field 'render.clip': at most 6 clip planes, got 7",
        ),
        (
            "[[render.clip.planes]]\nnormal = [1.0, 0.0, 0.0]\noffset = 1.0".to_string(),
            "offset",
        ),
    ] {
        // The clip tables replaced, the rest of the file kept.
        let mut lines: Vec<&str> = Vec::new();
        let mut in_clip = false;
        for l in text.lines() {
            if l.starts_with('[') {
                in_clip = l.starts_with("[render.clip") || l.starts_with("[[render.clip");
            }
            if !in_clip {
                lines.push(l);
            }
        }
        let broken = format!("{}\n{bad}\n", lines.join("\n"));
        let err = Preset::parse(&broken, std::path::Path::new("bad.toml"))
            .expect_err("bad clip")
            .to_string();
        assert!(err.contains(what), "{what}: {err}");
    }
    for (arg, what) in [
        ("0,0,0,1", "must not be zero"),
        ("1,0,0", "needs four"),
        ("1,0,0,y", "four numbers"),
        ("1,0,nan,0", "must be finite"),
    ] {
        let err = ClipPlane::parse(arg).expect_err(arg);
        assert!(err.contains(what), "{arg}: {err}");
    }
    let p = ClipPlane::parse(" 0, 2, 0, 3 ").expect("plane");
    assert_eq!(p.unit(), (DVec3::Y, 1.5));
}
