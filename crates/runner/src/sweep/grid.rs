//! The grid of a sweep: its axes as `--grid key=v1,v2,...` gives them, the checks made
//! before anything runs, `--shard i/n`, and the decoding of a run index into its grid values.

use crate::error::{Argument, Error, Text};
use tddob_lab::scene::key_within as within;

/// Most runs in one sweep grid (the product of its axes' lengths), checked before anything
/// is allocated or run: every run writes a folder.
pub const MAX_RUNS: usize = 100_000;

/// One axis of the grid: a dotted key and its values (as `--set` reads them).
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<String>,
}

/// What is unbalanced in an axis's values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Unbalanced {
    #[error("an unmatched `{0}`")]
    Unmatched(char),
    #[error("an unclosed quote")]
    UnclosedQuote,
    #[error("a `{0}` is missing")]
    Missing(char),
}

/// A grid of more runs than [`MAX_RUNS`]: its axes' lengths.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "the grid has {} runs, more than the limit of {MAX_RUNS}",
    .0.iter().map(usize::to_string).collect::<Vec<_>>().join(" × ")
)]
pub struct TooManyRuns(pub Vec<usize>);

/// Splits `v1,v2,...` at the commas outside brackets, braces and quotes, so that a value may
/// be an array or an inline table: `{type="low-pass", order=1, bandwidth=10},{type="identity"}`.
fn split_values(text: &str) -> Result<Vec<String>, Unbalanced> {
    let mut values = Vec::new();
    let mut current = String::new();
    let mut depth: Vec<char> = Vec::new();
    let mut quote: Option<char> = None;
    let mut escaped = false;
    for c in text.chars() {
        if let Some(q) = quote {
            if escaped {
                escaped = false;
            } else if c == '\\' && q == '"' {
                escaped = true;
            } else if c == q {
                quote = None;
            }
            current.push(c);
            continue;
        }
        match c {
            '"' | '\'' => quote = Some(c),
            '[' => depth.push(']'),
            '{' => depth.push('}'),
            ']' | '}' => {
                let open = depth.pop();
                if open != Some(c) {
                    return Err(Unbalanced::Unmatched(c));
                }
            }
            ',' if depth.is_empty() => {
                values.push(std::mem::take(&mut current));
                continue;
            }
            _ => {}
        }
        current.push(c);
    }
    if quote.is_some() {
        return Err(Unbalanced::UnclosedQuote);
    }
    if let Some(c) = depth.last() {
        return Err(Unbalanced::Missing(*c));
    }
    values.push(current);
    Ok(values
        .into_iter()
        .map(|v| v.trim().to_string())
        .filter(|v| !v.is_empty())
        .collect())
}

/// Parses `key=v1,v2,...`; a value may be an inline table or array (its commas do not split).
pub fn parse_axis(text: &str) -> Result<Axis, Error> {
    let bad = |problem: String| Error::argument(Argument::Grid, Some(text.to_string()), problem);
    let (key, values) = text
        .split_once('=')
        .ok_or_else(|| bad("expected key=v1,v2,...".into()))?;
    let values = split_values(values).map_err(|why| bad(format!("the values have {why}")))?;
    if key.trim().is_empty() || values.is_empty() {
        return Err(bad("needs a key and at least one value".into()));
    }
    Ok(Axis {
        key: key.trim().to_string(),
        values,
    })
}

/// The axes of `texts` (each `key=v1,v2,...`), checked as a grid ([`check_grid`]).
pub fn axes(texts: &[String]) -> Result<Vec<Axis>, Error> {
    let grid = texts
        .iter()
        .map(|t| parse_axis(t))
        .collect::<Result<Vec<_>, _>>()?;
    check_grid(&grid)?;
    Ok(grid)
}

/// The number of runs of `grid`, when it is at most [`MAX_RUNS`].
pub(super) fn runs_of(grid: &[(String, Vec<String>)]) -> Result<usize, TooManyRuns> {
    let mut product: usize = 1;
    for (_, values) in grid {
        product = product
            .checked_mul(values.len())
            .filter(|p| *p <= MAX_RUNS)
            .ok_or_else(|| TooManyRuns(grid.iter().map(|(_, v)| v.len()).collect()))?;
    }
    Ok(product)
}

/// The first axis key that comes again in `keys`, if one does.
pub(super) fn repeated_key<'a>(keys: impl Iterator<Item = &'a str>) -> Option<&'a str> {
    let mut seen = std::collections::BTreeSet::new();
    keys.into_iter().find(|k| !seen.insert(*k))
}

/// Checks a grid before anything runs: at least one axis, each key once, and at most
/// [`MAX_RUNS`] runs. Returns the number of runs.
pub fn check_grid(grid: &[Axis]) -> Result<usize, Error> {
    if grid.is_empty() {
        return Err(Error::argument(
            Argument::Grid,
            None,
            "give at least one key=v1,v2,... axis",
        ));
    }
    if let Some(key) = repeated_key(grid.iter().map(|a| a.key.as_str())) {
        return Err(Error::argument(
            Argument::Grid,
            Some(key.to_string()),
            Text::from("the key is given twice; put every value in one ").and(Argument::Grid),
        ));
    }
    if let Some((inner, outer)) = nested_keys(grid.iter().map(|a| a.key.as_str())) {
        return Err(Error::argument(
            Argument::Grid,
            Some(inner.to_string()),
            format!(
                "the key lies inside `{outer}`, which is also an axis: each value of `{outer}` replaces the whole table, so one axis would set what the other already set; grid one of them"
            ),
        ));
    }
    let pairs: Vec<(String, Vec<String>)> = grid
        .iter()
        .map(|a| (a.key.clone(), a.values.clone()))
        .collect();
    runs_of(&pairs).map_err(|m| Error::argument(Argument::Grid, None, m.to_string()))
}

/// The first pair of different keys `(inner, outer)` of which one lies inside the other.
fn nested_keys<'a>(keys: impl Iterator<Item = &'a str> + Clone) -> Option<(&'a str, &'a str)> {
    keys.clone().find_map(|inner| {
        keys.clone()
            .find(|outer| *outer != inner && within(inner, outer))
            .map(|outer| (inner, outer))
    })
}

/// The first `--set` override (as given) whose key is an axis's, or lies inside one, or holds
/// one: the grid and the override would both set it, and which one wins is the order they
/// are applied in. Returns the override and the axis key.
pub fn overridden_axis<'a>(
    overrides: &'a [String],
    grid: &'a [Axis],
) -> Option<(&'a str, &'a str)> {
    overrides.iter().find_map(|o| {
        let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
        grid.iter()
            .find(|a| within(key, &a.key) || within(&a.key, key))
            .map(|a| (o.as_str(), a.key.as_str()))
    })
}

/// Parses `i/n` with `0 <= i < n <= MAX_RUNS`.
pub fn parse_shard(text: &str) -> Result<(usize, usize), Error> {
    let bad = || {
        Error::argument(
            Argument::Shard,
            Some(text.to_string()),
            format!("expected i/n with 0 <= i < n <= {MAX_RUNS}, e.g. 0/4"),
        )
    };
    let (i, n) = text.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i >= n || n > MAX_RUNS {
        return Err(bad());
    }
    Ok((i, n))
}

/// The grid values of run `index` (first axis slowest), `None` past the grid.
pub fn point(grid: &[(String, Vec<String>)], index: usize) -> Option<Vec<(String, String)>> {
    let mut rest = index;
    let mut out = Vec::with_capacity(grid.len());
    for (key, values) in grid.iter().rev() {
        if values.is_empty() {
            return None;
        }
        out.push((key.clone(), values[rest % values.len()].clone()));
        rest /= values.len();
    }
    out.reverse();
    (rest == 0).then_some(out)
}

/// Every combination of the axes, first axis slowest: `(run index, [(key, value)])`. The
/// grid must have been checked ([`check_grid`]).
pub fn combinations(grid: &[Axis]) -> Vec<(usize, Vec<(String, String)>)> {
    let pairs: Vec<(String, Vec<String>)> = grid
        .iter()
        .map(|a| (a.key.clone(), a.values.clone()))
        .collect();
    let runs = runs_of(&pairs).unwrap_or(0);
    (0..runs)
        .filter_map(|i| point(&pairs, i).map(|p| (i, p)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_is_the_cartesian_product_first_axis_slowest() {
        let grid = [parse_axis("a=1,2").unwrap(), parse_axis("b=x,y,z").unwrap()];
        let runs = combinations(&grid);
        assert_eq!(runs.len(), 6);
        assert_eq!(
            runs[4].1,
            vec![
                ("a".to_string(), "2".to_string()),
                ("b".to_string(), "y".to_string())
            ]
        );
    }

    #[test]
    fn shards_are_checked() {
        assert_eq!(parse_shard("1/4").unwrap(), (1, 4));
        assert!(parse_shard("3/2").is_err());
        assert!(parse_shard("0/0").is_err());
        assert!(parse_shard("0/18446744073709551615").is_err());
        assert!(parse_shard("x").is_err());
        assert!(parse_axis("a=").is_err());
    }

    #[test]
    fn grid_values_split_only_at_top_level_commas() {
        let axis = parse_axis(
            "controller.q_filter={type=\"low-pass\", order=1, bandwidth=10},{type=\"identity\"}",
        )
        .unwrap();
        assert_eq!(
            axis.values,
            [
                "{type=\"low-pass\", order=1, bandwidth=10}",
                "{type=\"identity\"}"
            ]
        );
        assert_eq!(
            parse_axis("plant.gravity=[0,0,-9.81],[0,0,-1.62]")
                .unwrap()
                .values,
            ["[0,0,-9.81]", "[0,0,-1.62]"]
        );
        assert_eq!(
            parse_axis("name=\"a,b\",c").unwrap().values,
            ["\"a,b\"", "c"]
        );
        assert!(parse_axis("a={x=1").is_err());
        assert!(parse_axis("a=\"open").is_err());
    }

    #[test]
    fn a_huge_grid_is_refused_before_it_is_allocated() {
        let axis = |k: &str| Axis {
            key: k.into(),
            values: (0..1000).map(|v| v.to_string()).collect(),
        };
        let e = check_grid(&[axis("a"), axis("b"), axis("c")]).unwrap_err();
        assert!(e.to_string().contains("limit of 100000"), "{e}");
        assert_eq!(check_grid(&[axis("a"), axis("b")]).ok(), None);
        assert_eq!(check_grid(&[axis("a")]).ok(), Some(1000));
    }

    #[test]
    fn an_axis_inside_another_or_under_an_override_is_refused() {
        let axis = |text: &str| parse_axis(text).unwrap();
        let e = check_grid(&[
            axis("c.q.bandwidth=10,100"),
            axis("c.q={type=\"identity\"}"),
        ])
        .unwrap_err();
        assert!(e.to_string().contains("inside `c.q`"), "{e}");
        // Siblings and keys that only share a prefix of letters are separate axes.
        assert_eq!(
            check_grid(&[axis("c.kp=1,2"), axis("c.kpx=1")]).ok(),
            Some(2)
        );
        assert_eq!(
            check_grid(&[axis("c.q.a=1"), axis("c.q.b=1,2")]).ok(),
            Some(2)
        );
        let grid = [axis("c.q.bandwidth=10,100")];
        for set in [
            "c.q={type=\"identity\"}",
            "c.q.bandwidth=5",
            " c.q.bandwidth.x =1",
        ] {
            assert!(
                overridden_axis(&[set.to_string()], &grid).is_some(),
                "{set}"
            );
        }
        assert_eq!(overridden_axis(&["c.kp=5".to_string()], &grid), None);
    }

    #[test]
    fn a_point_is_decoded_first_axis_slowest() {
        let grid = vec![
            ("a".to_string(), vec!["1".to_string(), "2".to_string()]),
            ("b".to_string(), vec!["x".into(), "y".into(), "z".into()]),
        ];
        assert_eq!(
            point(&grid, 4).unwrap(),
            [
                ("a".to_string(), "2".to_string()),
                ("b".to_string(), "y".to_string())
            ]
        );
        assert!(point(&grid, 6).is_none());
    }
}
