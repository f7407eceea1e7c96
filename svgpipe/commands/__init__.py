"""What the CLI's commands do beyond option parsing: reading their files, writing their outputs."""
