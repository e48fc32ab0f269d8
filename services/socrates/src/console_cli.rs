//! `socrates console`: the operator console alone, a Zenoh client of a running system.

use anyhow::{Context, Result};

use crate::cli::{keys, public_host, ConsoleArgs, ConsoleAuthArgs};

/// `socrates console` (or `--hash-password`).
pub async fn console(args: ConsoleArgs) -> Result<()> {
    if args.hash_password {
        let mut line = String::new();
        std::io::stdin().read_line(&mut line).context("reading the password from stdin")?;
        println!("{}", socrates_console::hash_password(line.trim_end_matches(['\r', '\n']))?);
        return Ok(());
    }
    let keys = keys(&args.net)?;
    let (hash, generated) = console_password(&args.auth)?;
    let mut cfg = socrates_console::ConsoleConfig::new(hash, args.maps);
    cfg.default_map = args.map;
    cfg.demos_out = args.demos_out;
    cfg.secure_cookie = args.secure_cookie;
    cfg.public_hosts = args.public_urls.iter().map(|u| public_host(u)).collect::<Result<_>>()?;
    let bind = args.bind;
    let listener = tokio::net::TcpListener::bind(bind).await.with_context(|| format!("listening on {bind}"))?;
    print_console_url(&listener, generated.as_deref())?;
    let session = args.net.open_session().await?;
    socrates_console::run(listener, session, keys, cfg, socrates_runtime::shutdown_signal()).await?;
    Ok(())
}

/// The console's password hash, and the password itself when it was made here.
pub fn console_password(args: &ConsoleAuthArgs) -> Result<(String, Option<String>)> {
    // An empty value (compose passes unset variables as "") means none was given.
    if let Some(h) = args.password_hash.as_deref().map(str::trim).filter(|h| !h.is_empty()) {
        return Ok((h.to_owned(), None));
    }
    if let Some(f) = &args.password_hash_file {
        let h = std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
        return Ok((h.trim().to_owned(), None));
    }
    let password = socrates_console::random_password();
    Ok((socrates_console::hash_password(&password)?, Some(password)))
}

pub fn print_console_url(listener: &tokio::net::TcpListener, generated: Option<&str>) -> Result<()> {
    let addr = listener.local_addr()?;
    println!("console: open http://{addr}/");
    match generated {
        Some(p) => {
            println!("console: log in with the password {p} (made for this run; give --password-hash to choose one)")
        }
        None => println!("console: log in with the configured password"),
    }
    Ok(())
}
