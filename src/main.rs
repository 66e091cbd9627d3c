use clap::Parser;

fn main() {
    let cli = sunsky::cli::Cli::parse();
    if let Err(e) = sunsky::cli::run(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
