use clap::Parser;

fn main() {
    let cli = asphodel::cli::Cli::parse();
    std::process::exit(asphodel::cli::main_with(cli));
}
