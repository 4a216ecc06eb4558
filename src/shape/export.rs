//! The TPS file format (Rohlf's tpsDig; read by geomorph `readland.tps` and
//! MorphoJ): per specimen a line `LM=p` (`LM3=p` for 3-D), p coordinate
//! lines separated by spaces, then `ID=name`. Numbers are written in the
//! shortest form that reads back to the same double.

use super::Config;
use std::fmt::Write;

/// Formats configurations as TPS text (`names[i]` becomes `ID=`).
pub fn to_tps(configs: &[Config], names: &[String]) -> String {
    let mut s = String::new();
    for (c, name) in configs.iter().zip(names) {
        let (p, k) = c.shape();
        let tag = if k == 3 { "LM3" } else { "LM" };
        let _ = writeln!(s, "{tag}={p}");
        for i in 0..p {
            let row: Vec<String> = (0..k).map(|d| format!("{}", c[(i, d)])).collect();
            let _ = writeln!(s, "{}", row.join(" "));
        }
        // ID values must stay on one line
        let id: String = name
            .chars()
            .map(|ch| if ch == '\n' || ch == '\r' { ' ' } else { ch })
            .collect();
        let _ = writeln!(s, "ID={id}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A minimal reader following geomorph's `scanTPS`: blocks start at
    /// `LM=`/`LM3=`, coordinate lines are those without `=`.
    fn read_back(text: &str) -> Vec<(String, Vec<Vec<f64>>)> {
        let mut out: Vec<(String, Vec<Vec<f64>>)> = Vec::new();
        for line in text.lines() {
            if line.starts_with("LM") {
                out.push((String::new(), Vec::new()));
            } else if let Some(id) = line.strip_prefix("ID=") {
                out.last_mut().unwrap().0 = id.to_string();
            } else {
                let v = line
                    .split_whitespace()
                    .map(|x| x.parse().unwrap())
                    .collect();
                out.last_mut().unwrap().1.push(v);
            }
        }
        out
    }

    #[test]
    fn round_trips_exactly() {
        let a = Config::from_row_slice(2, 2, &[0.1, -2.5e-7, 1.0 / 3.0, 4.0]);
        let b = Config::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 4.0]);
        let t = to_tps(&[a.clone(), b], &["spec A".into(), "2".into()]);
        assert!(t.starts_with("LM=2\n"));
        let r = read_back(&t);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].0, "spec A");
        assert_eq!(r[0].1[1][0], 1.0 / 3.0);
        assert_eq!(r[0].1[0][1], -2.5e-7);
        let t3 = to_tps(&[Config::zeros(1, 3)], &["x".into()]);
        assert!(t3.starts_with("LM3=1\n0 0 0\n"));
    }
}
