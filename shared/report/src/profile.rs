//! Latency distributions read back from files, to hold the rig against the machine itself:
//! HdrHistogram `.hgrm` percentile distributions (what plant-proc and the bare round trip
//! write) and cyclictest's histograms (`cyclictest -h N`: one line per microsecond bucket).
//! Microseconds throughout.

use cdpr_latency::Percentiles;

/// A latency distribution: `(quantile, value)` points in increasing order, and its summary.
#[derive(Debug, Clone, PartialEq)]
pub struct Distribution {
    pub points: Vec<(f64, f64)>,
    pub percentiles: Percentiles,
}

/// Why a file could not be read as a distribution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProfileError {
    #[error("line {line}: {problem}: {text:?}")]
    Line { line: usize, problem: String, text: String },
    #[error("no values")]
    Empty,
}

impl Distribution {
    /// The value at quantile `q` (the smallest point at or past it).
    pub fn value_at(&self, q: f64) -> f64 {
        self.points
            .iter()
            .find(|(p, _)| *p >= q)
            .or(self.points.last())
            .map_or(f64::NAN, |&(_, v)| v)
    }

    fn summarise(points: Vec<(f64, f64)>, count: u64, max: f64) -> Result<Self, ProfileError> {
        if points.is_empty() || count == 0 {
            return Err(ProfileError::Empty);
        }
        let mut d = Distribution {
            points,
            percentiles: Percentiles::default(),
        };
        d.percentiles = Percentiles {
            p50: d.value_at(0.5),
            p90: d.value_at(0.9),
            p99: d.value_at(0.99),
            p999: d.value_at(0.999),
            p9999: d.value_at(0.9999),
            max,
            count,
        };
        Ok(d)
    }
}

fn bad(line: usize, problem: &str, text: &str) -> ProfileError {
    ProfileError::Line {
        line: line + 1,
        problem: problem.into(),
        text: text.into(),
    }
}

/// Reads `.hgrm` text (`Value Percentile TotalCount 1/(1-Percentile)` rows, `#[Max = …,
/// Total count = …]` footer).
pub fn parse_hgrm(text: &str) -> Result<Distribution, ProfileError> {
    let mut points = Vec::new();
    let (mut max, mut count) = (None, None);
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.starts_with("#[Max") {
            let field = |name: &str| {
                l.split(',')
                    .find(|part| part.contains(name))
                    .and_then(|part| part.split('=').nth(1))
                    .map(|v| v.trim().trim_end_matches(']').trim().to_string())
            };
            max = field("Max").and_then(|v| v.parse::<f64>().ok());
            count = field("Total count").and_then(|v| v.parse::<u64>().ok());
            if max.is_none() || count.is_none() {
                return Err(bad(i, "unreadable footer", line));
            }
            continue;
        }
        if l.is_empty() || l.starts_with('#') || l.starts_with("Value") {
            continue;
        }
        let cols: Vec<&str> = l.split_whitespace().collect();
        let (Some(v), Some(q)) = (
            cols.first().and_then(|v| v.parse::<f64>().ok()),
            cols.get(1).and_then(|q| q.parse::<f64>().ok()),
        ) else {
            return Err(bad(i, "expected a value and a percentile", line));
        };
        if !(v.is_finite() && (0.0..=1.0).contains(&q)) {
            return Err(bad(i, "value not finite or percentile outside [0, 1]", line));
        }
        points.push((q, v));
    }
    let (Some(max), Some(count)) = (max, count) else {
        return Err(bad(
            text.lines().count(),
            "no `#[Max = ..., Total count = ...]` footer",
            "",
        ));
    };
    Distribution::summarise(points, count, max)
}

/// Reads cyclictest's `-h` output for one thread: `# Max Latencies: N` and bucket lines
/// `latency_us count`. Samples past the histogram's range (overflows) count at the maximum.
pub fn parse_cyclictest(text: &str) -> Result<Distribution, ProfileError> {
    let mut buckets: Vec<(f64, u64)> = Vec::new();
    let (mut max, mut overflows) = (None, 0u64);
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if let Some(rest) = l.strip_prefix("# Max Latencies:") {
            max = rest.split_whitespace().next().and_then(|v| v.parse::<f64>().ok());
            if max.is_none() {
                return Err(bad(i, "unreadable maximum", line));
            }
            continue;
        }
        if let Some(rest) = l.strip_prefix("# Histogram Overflows:") {
            overflows = match rest.split_whitespace().next().map(str::parse::<u64>) {
                Some(Ok(n)) => n,
                _ => return Err(bad(i, "unreadable overflow count", line)),
            };
            continue;
        }
        if l.is_empty() || l.starts_with('#') || !l.as_bytes()[0].is_ascii_digit() {
            continue;
        }
        let cols: Vec<&str> = l.split_whitespace().collect();
        let (Some(v), Some(n)) = (
            cols.first().and_then(|v| v.parse::<f64>().ok()),
            cols.get(1).and_then(|n| n.parse::<u64>().ok()),
        ) else {
            return Err(bad(i, "expected a latency and a count", line));
        };
        if n > 0 {
            buckets.push((v, n));
        }
    }
    let max = max.or(buckets.last().map(|b| b.0)).ok_or(ProfileError::Empty)?;
    if overflows > 0 {
        buckets.push((max, overflows));
    }
    let count: u64 = buckets.iter().map(|b| b.1).sum();
    let mut seen = 0;
    let points = buckets
        .iter()
        .map(|&(v, n)| {
            seen += n;
            (seen as f64 / count.max(1) as f64, v)
        })
        .collect();
    Distribution::summarise(points, count, max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use cdpr_latency::{Stage, StageHistograms};
    use proptest::prelude::*;

    #[test]
    fn an_hgrm_written_by_the_rig_reads_back_with_its_percentiles() {
        let mut h = StageHistograms::new();
        for us in 1..=1000 {
            h.record(Stage::RoundTrip, us * 1000);
        }
        let mut text = Vec::new();
        h.write_hgrm(Stage::RoundTrip, &mut text).expect("write");
        let d = parse_hgrm(&String::from_utf8(text).expect("utf-8")).expect("parse");
        let want = h.percentiles(Stage::RoundTrip);
        assert_eq!(d.percentiles.count, 1000);
        assert!((d.percentiles.max - want.max).abs() < 1.0, "{d:?}");
        for (got, want) in [(d.percentiles.p50, want.p50), (d.percentiles.p99, want.p99)] {
            assert!((got - want).abs() <= 0.01 * want, "{got} vs {want}");
        }
    }

    #[test]
    fn a_cyclictest_histogram_gives_its_percentiles_and_counts_overflows_at_the_maximum() {
        let mut text = String::from("# Histogram\n");
        for us in 0..100 {
            text += &format!("{us:06} {:06}\n", if us >= 10 { 1 } else { 0 });
        }
        text += "# Total: 000000092\n# Max Latencies: 00500\n# Histogram Overflows: 00002\n";
        let d = parse_cyclictest(&text).expect("parse");
        assert_eq!(d.percentiles.count, 92);
        assert_eq!(d.percentiles.max, 500.0);
        assert_eq!(d.value_at(0.0), 10.0);
        // 46 of 92 samples are at or below 55 us.
        assert_eq!(d.percentiles.p50, 55.0);
        assert_eq!(d.percentiles.p99, 500.0, "the top 2% overflowed");
    }

    #[test]
    fn garbage_is_refused_with_its_line() {
        let e = parse_hgrm("Value Percentile\n12.0 banana 3 4\n").expect_err("bad row");
        assert!(e.to_string().starts_with("line 2"), "{e}");
        assert_eq!(parse_cyclictest("# nothing\n"), Err(ProfileError::Empty));
    }

    proptest! {
        #[test]
        fn random_text_never_panics(text in "\\PC{0,200}") {
            let _ = parse_hgrm(&text);
            let _ = parse_cyclictest(&text);
        }
    }
}
