//! The evaluation report: `report.md`, `report.html` (images embedded), `results.json` and the
//! charts (`charts/*.svg|png`). Both documents come from one list of blocks, so they say the same.

use super::charts::{day_cycle_chart, error_bars, Series};
use super::{EvalResults, Protocol, SettingResult, Stat};
use anyhow::{Context, Result};
use base64::Engine;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

enum Block {
    Heading(u8, String),
    Para(String),
    Table(Vec<String>, Vec<Vec<String>>),
    /// Path relative to the report folder, caption.
    Image(String, String),
}

fn pct(x: f64) -> String {
    if x.is_nan() {
        "n/a".into()
    } else if x.is_infinite() {
        "missing".into()
    } else if x < 0.001 {
        format!("{:.3}%", 100.0 * x)
    } else {
        format!("{:.1}%", 100.0 * x)
    }
}

fn rgb(v: [f64; 3]) -> String {
    format!("{:.3}, {:.3}, {:.3}", v[0], v[1], v[2])
}

fn opt_rgb(v: Option<[f64; 3]>) -> String {
    v.map_or("—".into(), rgb)
}

fn mean(v: [f64; 3]) -> f64 {
    (v[0] + v[1] + v[2]) / 3.0
}

fn stat(s: Option<Stat>) -> (String, String) {
    s.map_or(("—".into(), "—".into()), |s| (pct(s.median), pct(s.worst)))
}

/// Writes everything; returns the files written.
pub fn write(res: &EvalResults, out: &Path) -> Result<Vec<PathBuf>> {
    let charts_dir = out.join("charts");
    sunsky_io::output::create_dir_named(&charts_dir)?;
    let mut files = vec![];
    let mut b: Vec<Block> = vec![];
    let s = &res.settings;
    let m = &res.machine;
    b.push(Block::Heading(1, "sunsky evaluation: the thesis's protocols".into()));
    b.push(Block::Para(format!(
        "Machine {} ({}, {} CPU threads), device {}. Resolution {}x{}, digital view N = {} hemisphere lights at {}² shadow maps, \
         camera view and truth M = {} lights (reference fidelity; N = M is matched fidelity). Day cycle {} frames. \
         Relative error = |estimate − truth| / truth per channel. Total {:.0} s.",
        m.host,
        m.cpu,
        m.cores,
        m.device,
        s.width,
        s.height,
        s.lights.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", "),
        s.shadow_res,
        s.ref_lights,
        s.day_frames,
        res.seconds
    )));
    b.push(Block::Table(
        vec!["protocol".into(), "time (s)".into()],
        res.timings.iter().map(|t| vec![t.protocol.name().into(), format!("{:.1}", t.seconds)]).collect(),
    ));

    // Summary.
    b.push(Block::Heading(2, "Summary".into()));
    b.push(Block::Para(
        "Median and worst relative error of La and Ld over scenes, settings (or frames) and channels. \
         For the day cycle the thesis published only each day's minimum and maximum; its row compares those with the true minimum and maximum."
            .into(),
    ));
    let mut rows = vec![];
    for r in &res.summary {
        let (tla, tla_w) = stat(r.thesis_la);
        let (tld, tld_w) = stat(r.thesis_ld);
        rows.push(vec![
            r.protocol.name().into(),
            r.lights.to_string(),
            pct(r.sunsky_la.median),
            pct(r.sunsky_la.worst),
            pct(r.sunsky_ld.median),
            pct(r.sunsky_ld.worst),
            tla,
            tla_w,
            tld,
            tld_w,
        ]);
    }
    b.push(Block::Table(
        [
            "protocol",
            "N",
            "sunsky La median",
            "La worst",
            "sunsky Ld median",
            "Ld worst",
            "thesis La median",
            "La worst",
            "thesis Ld median",
            "Ld worst",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    ));
    if !res.day_cycles.is_empty() {
        b.push(Block::Para(
            "Day cycle: max − min of the estimate over the day (the thesis's \"difference\" rows), R, G, B, against the true spread.".into(),
        ));
        let rows = res
            .day_cycles
            .iter()
            .map(|d| {
                vec![
                    d.scene.clone(),
                    d.lights.to_string(),
                    rgb(d.spread_la.truth),
                    rgb(d.spread_la.sunsky),
                    opt_rgb(d.spread_la.thesis),
                    rgb(d.spread_ld.truth),
                    rgb(d.spread_ld.sunsky),
                    opt_rgb(d.spread_ld.thesis),
                ]
            })
            .collect();
        b.push(Block::Table(
            [
                "scene",
                "N",
                "La spread truth",
                "La spread sunsky",
                "La spread thesis",
                "Ld spread truth",
                "Ld spread sunsky",
                "Ld spread thesis",
            ]
            .map(String::from)
            .to_vec(),
            rows,
        ));
    }

    // Day cycle charts.
    if !res.day_cycles.is_empty() {
        b.push(Block::Heading(2, "Day cycle".into()));
        for d in &res.day_cycles {
            b.push(Block::Heading(
                3,
                format!(
                    "{}, N = {} ({} estimates of {} captures, {} superseded; {:.0} FPS; {:.1} s)",
                    d.scene, d.lights, d.estimates, d.captures, d.superseded, d.fps, d.seconds
                ),
            ));
            let x: Vec<f64> = d.frames.iter().map(|&f| f as f64).collect();
            for (term, est, tru) in [("La", &d.sunsky_la, &d.true_la), ("Ld", &d.sunsky_ld, &d.true_ld)] {
                let stem = sunsky_io::output::join_inside(
                    &charts_dir,
                    format!("day_cycle_{}_n{}_{}", d.scene, d.lights, term),
                )?;
                let title = format!("Day cycle, {}, N = {}: {term} per channel", d.scene, d.lights);
                let paths = day_cycle_chart(&stem, &title, term, &Series { x: &x, y: est }, &Series { x: &x, y: tru })?;
                let rel = format!("charts/{}", paths[1].file_name().unwrap().to_string_lossy());
                b.push(Block::Image(
                    rel,
                    format!("{term}: crosses = sunsky's estimates, lines = truth (SVG beside it)"),
                ));
                files.extend(paths);
            }
            b.push(Block::Para(format!(
                "Relative error over the day: La median {}, worst {}; Ld median {}, worst {}.",
                pct(d.err_la.median),
                pct(d.err_la.worst),
                pct(d.err_ld.median),
                pct(d.err_ld.worst)
            )));
        }
    }

    // Static protocols.
    for p in [Protocol::SunStrength, Protocol::SunColour, Protocol::SkyColour] {
        let rs: Vec<&SettingResult> = res.static_results.iter().filter(|r| r.protocol == p).collect();
        if rs.is_empty() {
            continue;
        }
        b.push(Block::Heading(2, format!("Protocol {}", p.name())));
        let mut scenes: Vec<&str> = rs.iter().map(|r| r.scene.as_str()).collect();
        scenes.dedup();
        for scene in scenes {
            for &n in &s.lights {
                let sr: Vec<&&SettingResult> = rs.iter().filter(|r| r.scene == scene && r.lights == n).collect();
                if sr.is_empty() {
                    continue;
                }
                b.push(Block::Heading(3, format!("{scene}, N = {n}")));
                let rows = sr
                    .iter()
                    .map(|r| {
                        vec![
                            r.setting.to_string(),
                            rgb(r.true_la),
                            rgb(r.sunsky_la),
                            opt_rgb(r.thesis_la),
                            pct(mean(r.sunsky_err_la)),
                            r.thesis_err_la.map_or("—".into(), |e| pct(mean(e))),
                            rgb(r.true_ld),
                            rgb(r.sunsky_ld),
                            opt_rgb(r.thesis_ld),
                            pct(mean(r.sunsky_err_ld)),
                            r.thesis_err_ld.map_or("—".into(), |e| pct(mean(e))),
                            r.psnr_object_shadow_db.map_or("exact".into(), |x| format!("{x:.1}")),
                            r.thesis_psnr_object_shadow_db.map_or("—".into(), |x| format!("{x:.1}")),
                        ]
                    })
                    .collect();
                b.push(Block::Table(
                    [
                        "setting",
                        "true La",
                        "sunsky La",
                        "thesis La",
                        "La err sunsky",
                        "La err thesis",
                        "true Ld",
                        "sunsky Ld",
                        "thesis Ld",
                        "Ld err sunsky",
                        "Ld err thesis",
                        "PSNR obj+shadow (dB)",
                        "thesis model PSNR (dB)",
                    ]
                    .map(String::from)
                    .to_vec(),
                    rows,
                ));
                let labels: Vec<String> = sr.iter().map(|r| format!("setting {}", r.setting)).collect();
                let ours: Vec<(f64, f64)> =
                    sr.iter().map(|r| (100.0 * mean(r.sunsky_err_la), 100.0 * mean(r.sunsky_err_ld))).collect();
                let theirs: Vec<Option<(f64, f64)>> =
                    sr.iter().map(|r| Some((100.0 * mean(r.thesis_err_la?), 100.0 * mean(r.thesis_err_ld?)))).collect();
                let stem = sunsky_io::output::join_inside(&charts_dir, format!("{}_{scene}_n{n}_error", p.name()))?;
                let title = format!("{}, {scene}, N = {n}: relative error per setting", p.name());
                let paths = error_bars(&stem, &title, &labels, &ours, &theirs)?;
                let rel = format!("charts/{}", paths[1].file_name().unwrap().to_string_lossy());
                b.push(Block::Image(rel, "relative error per setting, sunsky against the thesis".into()));
                files.extend(paths);
                for r in &sr {
                    b.push(Block::Image(
                        r.compare_png.clone(),
                        format!(
                            "setting {}: truth | sunsky composite | thesis model | |composite − truth| (full red = 2% of peak)",
                            r.setting
                        ),
                    ));
                }
            }
        }
    }

    let json = out.join("results.json");
    sunsky_io::output::write_file_named(&json, serde_json::to_string_pretty(res)?)?;
    files.push(json);
    let md = out.join("report.md");
    sunsky_io::output::write_file_named(&md, markdown(&b))?;
    files.push(md);
    let html = out.join("report.html");
    sunsky_io::output::write_file_named(&html, html_doc(&b, out)?)?;
    files.push(html);
    Ok(files)
}

fn markdown(blocks: &[Block]) -> String {
    let mut s = String::new();
    for b in blocks {
        match b {
            Block::Heading(l, t) => {
                let _ = writeln!(s, "{} {t}\n", "#".repeat(*l as usize));
            }
            Block::Para(t) => {
                let _ = writeln!(s, "{t}\n");
            }
            Block::Table(head, rows) => {
                let _ = writeln!(s, "| {} |", head.join(" | "));
                let _ = writeln!(s, "|{}", "---|".repeat(head.len()));
                for r in rows {
                    let _ = writeln!(s, "| {} |", r.join(" | "));
                }
                s.push('\n');
            }
            Block::Image(path, caption) => {
                let _ = writeln!(s, "![{caption}]({path})\n\n*{caption}*\n");
            }
        }
    }
    s
}

fn escape(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn html_doc(blocks: &[Block], out: &Path) -> Result<String> {
    let mut s = String::from(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>sunsky evaluation</title>\n<style>\
         body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}\
         table{border-collapse:collapse;font-size:13px;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 6px;text-align:right}\
         th{background:#eee}figure{margin:1em 0}img{max-width:100%}figcaption{font-size:13px;color:#444}</style></head><body>\n",
    );
    for b in blocks {
        match b {
            Block::Heading(l, t) => {
                let _ = writeln!(s, "<h{l}>{}</h{l}>", escape(t));
            }
            Block::Para(t) => {
                let _ = writeln!(s, "<p>{}</p>", escape(t));
            }
            Block::Table(head, rows) => {
                s.push_str("<table><tr>");
                for h in head {
                    let _ = write!(s, "<th>{}</th>", escape(h));
                }
                s.push_str("</tr>\n");
                for r in rows {
                    s.push_str("<tr>");
                    for c in r {
                        let _ = write!(s, "<td>{}</td>", escape(c));
                    }
                    s.push_str("</tr>\n");
                }
                s.push_str("</table>\n");
            }
            Block::Image(path, caption) => {
                let p = out.join(path);
                let bytes = std::fs::read(&p).with_context(|| format!("embedding {}", p.display()))?;
                let data = base64::engine::general_purpose::STANDARD.encode(bytes);
                let _ = writeln!(
                    s,
                    "<figure><img alt=\"{0}\" src=\"data:image/png;base64,{data}\"><figcaption>{0}</figcaption></figure>",
                    escape(caption)
                );
            }
        }
    }
    s.push_str("</body></html>\n");
    Ok(s)
}
